//! The cycle of `benches/cycle.rs` (the same engine set-up and samples),
//! without criterion: for counting instructions, which a loaded machine does
//! not disturb as it does wall-clock time.
//!
//! ```text
//! cargo build --release -p compliant_pivot_core --example cycle_count
//! valgrind --tool=callgrind --callgrind-out-file=cg.out \
//!     target/release/examples/cycle_count [defaults|paper] [cycles]
//! callgrind_annotate --inclusive=yes cg.out | head -40
//! ```
//!
//! The inclusive count of `Engine::step` over `cycles` (20000 by default) is
//! the cost of one cycle. `--digest` prints, instead, a digest of every
//! output's bits, to check that a change keeps the outputs identical.

#[path = "../benches/common/mod.rs"]
mod common;

use common::{paper_config, regulating, ring};
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::params::Config;
use compliant_pivot_core::report::Output;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::hint::black_box;

/// Every number an output carries, bit for bit, and what is computed on demand.
fn digest(h: &mut DefaultHasher, engine: &Engine, o: &Output) {
    format!("{:?}", o.report).hash(h);
    let t = &o.twist;
    for c in t.linear.iter().chain(t.angular.iter()) {
        c.to_bits().hash(h);
    }
    for c in o.contact_force.iter() {
        c.to_bits().hash(h);
    }
    format!("{:?}", o.events).hash(h);
    let p = engine.poses();
    format!("{:?}", p.object_pose).hash(h);
    format!("{:?}", p.object_covariance).hash(h);
    format!("{:?}", p.target_pose).hash(h);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let check = args.iter().any(|a| a == "--digest");
    let args: Vec<&String> = args.iter().filter(|a| *a != "--digest").collect();
    let cfg = match args.first().map(|s| s.as_str()) {
        None | Some("defaults") => Config::default(),
        Some("paper") => paper_config(),
        Some(other) => panic!("unknown set-up {other}: defaults or paper"),
    };
    let cycles: u64 = args.get(1).map_or(20_000, |n| n.parse().expect("cycles"));
    let (mut engine, mut t) = regulating(cfg);
    let ring = ring();
    let mut h = DefaultHasher::new();
    for i in 1..=cycles {
        t += 0.001;
        let mut s = ring[i as usize % ring.len()];
        s.stamp = t;
        let o = black_box(engine.step(black_box(&s)));
        if check {
            digest(&mut h, &engine, &o);
        }
    }
    if check {
        println!("{:016x}", h.finish());
    }
}
