//! The messages exchanged once per tick between plants, the leader and agents.
//!
//! Every message is a fixed-size `#[repr(C)]` value of plain data ([`Message`]), so that a
//! shared-memory backend can place it in memory another process reads without serialisation,
//! and a network backend can serialise it (serde); this module knows no transport. Every
//! message carries the tick it belongs to so that no process ever acts on data of the wrong
//! tick.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

/// What a transport can carry.
///
/// # Safety
/// The type is `#[repr(C)]` and made only of plain data (integers, floats and arrays of
/// them): no pointers, references or heap. A shared-memory backend hands another process a
/// copy of its bytes, which must then be a valid value; [`TYPE_NAME`](Self::TYPE_NAME) is the
/// same in every process of a run and names this layout only.
pub unsafe trait Message: Copy + Debug + Send + Sync + 'static {
    /// The name of the type across processes (a backend checks it when two processes open
    /// the same topic).
    const TYPE_NAME: &'static str;

    /// The tick the message belongs to, if it belongs to one (a transport wakes a reader
    /// once the last message of a tick it waits for has come).
    fn tick_of(&self) -> Option<u64> {
        None
    }
}

/// Implements [`Message`] for plain-data message types, named `quadswarm::<Type>`; those
/// after `ticked:` belong to one tick, their field `tick`.
macro_rules! message {
    ($($t:ident),* ; ticked: $($u:ident),*) => {
        $(
            // SAFETY: each is `#[repr(C)]` with only integer, float and array fields (below).
            unsafe impl Message for $t {
                const TYPE_NAME: &'static str = concat!("quadswarm::", stringify!($t));
            }
        )*
        $(
            // SAFETY: as above.
            unsafe impl Message for $u {
                const TYPE_NAME: &'static str = concat!("quadswarm::", stringify!($u));
                fn tick_of(&self) -> Option<u64> {
                    Some(self.tick)
                }
            }
        )*
    };
}
message!(
    Ready;
    ticked: PlantState,
    Reference,
    SharedData,
    Command,
    ControllerTelemetry,
    Traffic
);

/// What a vehicle reports at tick `k`: its measured state and the rotor speeds it applied over
/// the previous step (docs/model.md §9.2: `O` in the attitude regressor uses those).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct PlantState {
    pub tick: u64,
    pub uav: u32,
    /// Number of ticks so far in which at least one rotor hit its speed limit.
    pub saturated_ticks: u32,
    /// Position `h_i` (m), earth frame.
    pub position: [f64; 3],
    /// Velocity `v_i` (m/s), earth frame.
    pub velocity: [f64; 3],
    /// Euler angles `[phi, theta, psi]` (rad), not wrapped.
    pub attitude: [f64; 3],
    /// Body rates `[p, q, r]` (rad/s).
    pub body_rates: [f64; 3],
    /// Rotor speeds `W_1..W_4` (rad/s) applied over the step that ended at this tick.
    pub rotor_speeds: [f64; 4],
    /// CLOCK_MONOTONIC time (ns) the runtime sent it at, for `quadswarm bench`'s hop
    /// latencies; 0 until sent. Nothing of the law or the outputs reads it.
    pub sent_ns: u64,
}
impl PlantState {
    /// `O = W1 - W2 + W3 - W4` of (28), from the rotor speeds of the previous step.
    pub fn rotor_imbalance(&self) -> f64 {
        let w = self.rotor_speeds;
        w[0] - w[1] + w[2] - w[3]
    }
}

/// The virtual leader's reference at tick `k`: desired trajectory `n(t)` and desired yaw.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct Reference {
    pub tick: u64,
    pub n: [f64; 3],
    pub n_dot: [f64; 3],
    pub n_ddot: [f64; 3],
    pub psi0: f64,
    pub psi0_dot: f64,
    /// CLOCK_MONOTONIC time (ns) the runtime sent it at, for `quadswarm bench`'s hop
    /// latencies; 0 until sent. Nothing of the law or the outputs reads it.
    pub sent_ns: u64,
}
/// What agent `i` shares with its neighbours at tick `k` (docs/model.md §3, §5, §9.1):
/// `h_i, v_i, F_i(t_k), F_i'(t_k)`, its yaw estimate `psi_i0`, and its estimates of the
/// leader's velocity and position (zero unless their remedies are on).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct SharedData {
    pub tick: u64,
    pub uav: u32,
    pub _pad: u32,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub formation: [f64; 3],
    pub formation_dot: [f64; 3],
    pub yaw_estimate: f64,
    /// Estimates of the desired yaw's rate `psi_0'` and of its rate (zero unless the
    /// yaw-observer remedy is on).
    pub yaw_rate_estimate: f64,
    pub yaw_acceleration_estimate: f64,
    pub leader_velocity_estimate: [f64; 3],
    /// Estimate of the leader's acceleration `n''` (zero unless the leader-motion observer
    /// remedy is on).
    pub leader_acceleration_estimate: [f64; 3],
    /// Estimate of the leader's jerk (zero unless the leader-motion observer remedy is on).
    pub leader_jerk_estimate: [f64; 3],
    /// Estimate of the leader's position `n` (zero unless the leader-position observer remedy
    /// is on).
    pub leader_position_estimate: [f64; 3],
    /// Estimate of `w_h` from the ramp observer (zero unless that remedy is on), so that a
    /// neighbour's `h_j'` is known as `v_j + w_h_hat_j` in `d alpha/dt`.
    pub position_disturbance_estimate: [f64; 3],
    /// How old (ticks) the sender's freshest information of the leader is, along the freshest
    /// path of messages from the leader to it: 0 for a UAV that heard the leader in the tick
    /// before. The link failsafe's measure of being cut off.
    pub leader_age: u64,
    /// 1 while the sender is cut off from the leader or still catching up after it (the link
    /// failsafe): its estimates and position are not yet the settled swarm's. 0 otherwise.
    pub catching_up: u64,
    /// CLOCK_MONOTONIC time (ns) the runtime sent it at, for `quadswarm bench`'s hop
    /// latencies; 0 until sent. Nothing of the law or the outputs reads it.
    pub sent_ns: u64,
}
/// Agent `i`'s command to its own vehicle for tick `k`: `(U_s, U_p, U_q, U_r)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct Command {
    pub tick: u64,
    pub uav: u32,
    pub _pad: u32,
    /// Specific thrust `U_s` (m/s^2).
    pub thrust: f64,
    /// Angular accelerations `[U_p, U_q, U_r]` (rad/s^2).
    pub torque: [f64; 3],
    /// CLOCK_MONOTONIC time (ns) the runtime sent it at, for `quadswarm bench`'s hop
    /// latencies; 0 until sent. Nothing of the law or the outputs reads it.
    pub sent_ns: u64,
}
impl Command {
    pub fn values(&self) -> [f64; 4] {
        [self.thrust, self.torque[0], self.torque[1], self.torque[2]]
    }
}

/// Controller internals of agent `i` at tick `k`, for recording and plotting.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct ControllerTelemetry {
    pub tick: u64,
    pub uav: u32,
    pub _pad: u32,
    /// Formation error `chi_i` (8).
    pub chi: [f64; 3],
    /// Velocity error `eta_i` (9).
    pub eta: [f64; 3],
    /// Commanded acceleration `u_i` (16), after any limit.
    pub accel_command: [f64; 3],
    /// Desired attitude `[phi_i0, theta_i0, psi_i0]` (22), (31).
    pub attitude_reference: [f64; 3],
    /// Attitude error `eps_i` (32).
    pub eps: [f64; 3],
    /// Body-rate error `rho_i` (33).
    pub rho: [f64; 3],
    pub mu_h: [f64; 3],
    pub mu_v: [f64; 3],
    pub theta_hat: [f64; 3],
    pub mu_m: [f64; 3],
    pub mu_n: [f64; 3],
    /// `Phihat_1` (3), `Phihat_2` (3), `Phihat_3` (2).
    pub phi_hat: [f64; 8],
    /// CLOCK_MONOTONIC time (ns) the runtime sent it at, for `quadswarm bench`'s hop
    /// latencies; 0 until sent. Nothing of the law or the outputs reads it.
    pub sent_ns: u64,
}
/// The most vehicles one [`Traffic`] message lists (the nearest ones).
pub const TRAFFIC_CAPACITY: usize = 8;

/// One vehicle another senses (`remedies.safety_filter`): where it is and how it moves
/// relative to the sensing vehicle, and its collision envelope.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct Contact {
    pub uav: u32,
    pub _pad: u32,
    /// Its position less the sensing vehicle's (m), earth frame.
    pub position: [f64; 3],
    /// Its velocity less the sensing vehicle's (m/s).
    pub velocity: [f64; 3],
    /// Its envelope radii `[x, y, z]` (m).
    pub radii: [f64; 3],
}

/// What UAV `uav` senses for tick `k`: the vehicles within the sensing range as of tick
/// `k - 1` (tick 0: as placed), nearest first; `contacts[..count]` are filled.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct Traffic {
    pub tick: u64,
    pub uav: u32,
    pub count: u32,
    pub contacts: [Contact; TRAFFIC_CAPACITY],
    /// CLOCK_MONOTONIC time (ns) the runtime sent it at; nothing of the law reads it.
    pub sent_ns: u64,
}

impl Traffic {
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts[..(self.count as usize).min(TRAFFIC_CAPACITY)]
    }
}

/// The orchestrator's grant: processes may publish ticks `< tick_limit`; `stop != 0` ends the
/// run early.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct RunControl {
    pub tick_limit: u64,
    pub stop: u32,
    pub _pad: u32,
}

// SAFETY: `#[repr(C)]` with only integer fields.
unsafe impl Message for RunControl {
    const TYPE_NAME: &'static str = "quadswarm::RunControl";

    /// A grant belongs to the last tick it allows; a stop to none, so it wakes every reader
    /// whatever it waits for.
    fn tick_of(&self) -> Option<u64> {
        match self.stop {
            0 => self.tick_limit.checked_sub(1),
            _ => None,
        }
    }
}

/// A process announces that all its ports exist (the start-up barrier).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[repr(C)]
pub struct Ready {
    pub pid: u32,
    pub _pad: u32,
}

/// Messages that belong to one tick.
pub trait Ticked {
    fn tick(&self) -> u64;
}

macro_rules! ticked {
    ($($t:ty),*) => { $( impl Ticked for $t { fn tick(&self) -> u64 { self.tick } } )* };
}
ticked!(
    PlantState,
    Reference,
    SharedData,
    Command,
    ControllerTelemetry,
    Traffic
);

/// The messages of a tick, stamped with their send time by the runtime.
pub trait Stamped: Ticked {
    fn sent_ns(&self) -> u64;
    fn set_sent_ns(&mut self, ns: u64);
}

macro_rules! stamped {
    ($($t:ty),*) => { $(
        impl Stamped for $t {
            fn sent_ns(&self) -> u64 { self.sent_ns }
            fn set_sent_ns(&mut self, ns: u64) { self.sent_ns = ns; }
        }
    )* };
}
stamped!(
    PlantState,
    Reference,
    SharedData,
    Command,
    ControllerTelemetry,
    Traffic
);
