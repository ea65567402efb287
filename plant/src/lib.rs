//! The vehicle: a quadrotor with its true parameters, its rotor mixer and the disturbances.
//! Pure logic, no IPC: the plant process (`quadswarm_orchestrator::roles::plant`) and the
//! in-process run both drive [`QuadrotorPlant`].

mod dynamics;
mod mixer;

pub use dynamics::{RigidBodyState, derivative};
pub use mixer::{Mixer, RotorOutput};

use quadswarm::config::VehicleParams;
use quadswarm::messages::{Command, PlantState};
use quadswarm::scenario::Disturbance;
use serde::{Deserialize, Serialize};

/// One quadrotor: state, true parameters, mixer, disturbance model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QuadrotorPlant {
    uav: u32,
    params: VehicleParams,
    gravity: f64,
    mixer: Mixer,
    disturbance: Disturbance,
    state: RigidBodyState,
    /// Rotor speeds applied over the last step (zero before the first, docs/model.md §9.2).
    rotor_speeds: [f64; 4],
    saturated_ticks: u32,
    tick: u64,
}

impl QuadrotorPlant {
    /// `uav` is the paper's 1-based id.
    pub fn new(
        uav: u32,
        params: VehicleParams,
        gravity: f64,
        disturbance: Disturbance,
        initial: RigidBodyState,
    ) -> Self {
        Self {
            uav,
            params,
            gravity,
            mixer: Mixer::new(&params),
            disturbance,
            state: initial,
            rotor_speeds: [0.0; 4],
            saturated_ticks: 0,
            tick: 0,
        }
    }

    pub fn state(&self) -> &RigidBodyState {
        &self.state
    }

    /// The state message for the current tick.
    /// Fault injection (tests of the runtimes' NaN detection): the velocity becomes NaN.
    pub fn inject_nan(&mut self) {
        self.state.velocity[0] = f64::NAN;
    }

    pub fn report(&self) -> PlantState {
        PlantState {
            tick: self.tick,
            uav: self.uav,
            saturated_ticks: self.saturated_ticks,
            position: self.state.position,
            velocity: self.state.velocity,
            attitude: self.state.attitude,
            body_rates: self.state.body_rates,
            rotor_speeds: self.rotor_speeds,
            sent_ns: 0,
        }
    }

    /// Applies `cmd` over `[t, t + dt]` (zero-order hold) with classic RK4, the disturbances
    /// evaluated at the stage times (docs/model.md §9.1), and advances to the next tick.
    /// Returns what the rotors actually produced.
    pub fn step(&mut self, cmd: &Command, t: f64, dt: f64) -> RotorOutput {
        let out = self.mixer.mix(cmd);
        if out.saturated {
            self.saturated_ticks += 1;
        }
        let f = |s: &RigidBodyState, tau: f64| {
            derivative(
                s,
                &out,
                &self.params,
                self.gravity,
                &self.disturbance.at(tau),
            )
        };
        let s = &self.state;
        let k1 = f(s, t);
        let k2 = f(&s.add_scaled(&k1, dt / 2.0), t + dt / 2.0);
        let k3 = f(&s.add_scaled(&k2, dt / 2.0), t + dt / 2.0);
        let k4 = f(&s.add_scaled(&k3, dt), t + dt);
        self.state = s.rk4_combine(&k1, &k2, &k3, &k4, dt);
        self.rotor_speeds = out.rotor_speeds;
        self.tick += 1;
        out
    }
}

impl QuadrotorPlant {
    /// The plant of UAV index `i` (0-based) of a scenario, in its initial state.
    pub fn from_scenario(s: &quadswarm::Scenario, i: usize) -> Self {
        let init = &s.spec.initial;
        let initial = RigidBodyState {
            position: init.positions[i],
            velocity: init.velocities.get(i).copied().unwrap_or_default(),
            attitude: init.attitudes.get(i).copied().unwrap_or_default(),
            body_rates: [0.0; 3],
        };
        Self::new(
            i as u32 + 1,
            s.vehicles[i],
            s.spec.gravity,
            Disturbance::scaled(s.spec.disturbance.kind, s.spec.disturbance.scale),
            initial,
        )
    }
}
