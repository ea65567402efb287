//! Cost of one plant tick, [`QuadrotorPlant::step`] (mixer, then RK4 with the disturbances at
//! the stage times), for UAV 1 of configs/paper5.toml under a hover command.
//!
//! The compute part of a plant process's tick; the transport part is
//! `quadswarm_runtime::iceoryx::pingpong`. Each measured step starts from a clone of the same
//! plant, so every iteration does the same work.
//!
//! `cargo bench -p quadswarm-plant --bench step` (add `-- --quick` for a short run).

use std::hint::black_box;
use std::path::Path;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use quadswarm::Scenario;
use quadswarm::messages::Command;
use quadswarm_plant::QuadrotorPlant;

fn plant_step(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5.toml");
    let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let plant = QuadrotorPlant::from_scenario(&s, 0);
    let dt = s.dt();
    // Hover-ish: specific thrust g, a small torque so the mixer's four rotors differ.
    let cmd = Command {
        uav: 1,
        thrust: s.spec.gravity,
        torque: [0.01, -0.01, 0.005],
        ..Command::default()
    };
    let t = 0.5;
    c.bench_function("plant_step/paper5", |b| {
        b.iter_batched_ref(
            || plant.clone(),
            |p| black_box(p.step(black_box(&cmd), black_box(t), dt)),
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, plant_step);
criterion_main!(benches);
