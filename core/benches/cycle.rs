//! One full cycle of the library: measurement forming + EKF predict + update +
//! controller + 3D twist, as the node runs it per wrench sample (1 kHz).
//! Target: at most 2 us a cycle (README records the figure).

mod common;

use common::{paper_config, regulating, ring};
use compliant_pivot_core::params::Config;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn cycle(c: &mut Criterion) {
    for (name, cfg) in [
        (
            "full cycle, defaults (forming + predict + update + control)",
            Config::default(),
        ),
        (
            "full cycle, the paper's estimator (config/paper.yaml)",
            paper_config(),
        ),
    ] {
        bench_one(c, name, cfg);
    }
}

fn bench_one(c: &mut Criterion, name: &str, cfg: Config) {
    let (mut engine, mut t) = regulating(cfg);
    let ring = ring();
    let mut i = 0usize;
    c.bench_function(name, |b| {
        b.iter(|| {
            i += 1;
            t += 0.001;
            let mut s = ring[i % ring.len()];
            s.stamp = t;
            black_box(engine.step(black_box(&s)))
        })
    });
}

criterion_group!(benches, cycle);
criterion_main!(benches);
