//! A bit-exact digest of what a run produced (every state, the reference, every command and
//! every telemetry value of every tick), to say whether two runtimes gave the same numbers
//! without writing them out. The send stamps are left out: they are times, not results.

use std::hash::Hasher;

use quadswarm::messages::{ControllerTelemetry, PlantState};
use rustc_hash::FxHasher;

use crate::runtime::FrameBuffers;

/// FxHash over the values' bits, one 64-bit word at a time. The orchestrator digests every
/// frame during the timed run, so the hash is on the bench's CPU budget: byte-wise FNV-1a
/// cost about 4 us per paper5 tick, this a tenth of that. Each step (add, then multiply by
/// an odd constant) is a bijection of the state for a given word and of the word for a given
/// state: two runs that differ in one value always give different digests.
#[derive(Default)]
pub struct Digest(FxHasher);

impl Digest {
    fn word(&mut self, w: u64) {
        self.0.write_u64(w);
    }

    fn floats(&mut self, xs: &[f64]) {
        for x in xs {
            self.word(x.to_bits());
        }
    }

    fn state(&mut self, s: &PlantState) {
        self.word(s.tick);
        self.word(u64::from(s.uav) << 32 | u64::from(s.saturated_ticks));
        for v in [s.position, s.velocity, s.attitude, s.body_rates] {
            self.floats(&v);
        }
        self.floats(&s.rotor_speeds);
    }

    fn telemetry(&mut self, t: &ControllerTelemetry) {
        self.word(t.tick);
        for v in [
            t.chi,
            t.eta,
            t.accel_command,
            t.attitude_reference,
            t.eps,
            t.rho,
            t.mu_h,
            t.mu_v,
            t.theta_hat,
            t.mu_m,
            t.mu_n,
        ] {
            self.floats(&v);
        }
        self.floats(&t.phi_hat);
    }

    /// Adds one tick's frame.
    pub fn frame(&mut self, f: &FrameBuffers) {
        let r = &f.reference;
        self.word(r.tick);
        for v in [r.n, r.n_dot, r.n_ddot] {
            self.floats(&v);
        }
        self.floats(&[r.psi0, r.psi0_dot]);
        for s in &f.states {
            self.state(s);
        }
        for c in &f.commands {
            self.word(c.tick);
            self.floats(&c.values());
        }
        for t in &f.telemetry {
            self.telemetry(t);
        }
    }

    pub fn finish(&self) -> u64 {
        self.0.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_bit_changes_the_digest_and_the_stamp_does_not() {
        let mut f = FrameBuffers::default();
        f.states.push(PlantState::default());
        let digest = |f: &FrameBuffers| {
            let mut d = Digest::default();
            d.frame(f);
            d.finish()
        };
        let base = digest(&f);
        f.states[0].sent_ns = 12345;
        assert_eq!(digest(&f), base, "the send stamp is not a result");
        f.states[0].position[2] = f64::from_bits(1);
        assert_ne!(digest(&f), base);
    }
}
