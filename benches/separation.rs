//! The closest approach of a swarm, every tick: the sort-and-sweep every runtime uses against
//! all pairs, on swarms spread as a formation flies (a 1 m-spaced circle, some off their slot).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use quadswarm::safety::{SeparationScan, closest_all_pairs};
use rand::{Rng, SeedableRng};

fn swarm(n: usize) -> Vec<[f64; 3]> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(n as u64);
    let r = (n as f64 / std::f64::consts::TAU).max(1.0);
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [
                r * a.cos() + rng.random_range(-0.3..0.3),
                r * a.sin() + rng.random_range(-0.3..0.3),
                rng.random_range(-0.2..0.2),
            ]
        })
        .collect()
}

fn closest(c: &mut Criterion) {
    let mut g = c.benchmark_group("closest_approach");
    for n in [5, 64, 256] {
        let positions = swarm(n);
        let radii = vec![[0.3875, 0.3875, 0.96875]; n];
        let mut overlapping = vec![false; n];
        let mut scan = SeparationScan::new(radii.clone());
        g.bench_with_input(BenchmarkId::new("sweep", n), &positions, |b, p| {
            b.iter(|| scan.scan(p, &mut overlapping))
        });
        g.bench_with_input(BenchmarkId::new("all_pairs", n), &positions, |b, p| {
            b.iter(|| closest_all_pairs(p, &radii, &mut overlapping))
        });
    }
    g.finish();
}

criterion_group!(benches, closest);
criterion_main!(benches);
