//! The vehicle of the plant's tests: the project's parameters (docs/model.md §8).

use quadswarm::config::{MixerKind, VehicleParams};

pub fn vehicle(mixer: MixerKind) -> VehicleParams {
    VehicleParams {
        mass: 2.5,
        inertia: [0.0291, 0.0291, 0.0467],
        arm_length: 0.225,
        thrust_coefficient: 1.29e-5,
        drag_coefficient: 1.74e-7,
        rotor_inertia: 6e-5,
        translational_drag: [0.01; 3],
        rotational_drag: [0.012; 3],
        rotor_speed_min: 0.0,
        rotor_speed_max: 1200.0,
        mixer,
    }
}
