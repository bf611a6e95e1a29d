//! The library's cycle allocates nothing in steady state (issue "Latency you
//! can prove"): a counting global allocator around a few thousand cycles of
//! forming, prediction, update, control and the 3D twist, after warm-up.
//! Counts, not times: the assertion holds on any machine. Only the test's
//! own thread is counted: the test harness's main thread may allocate while
//! it waits for the test (a blocking channel receive), which on a loaded
//! machine can fall inside the counted window.

mod common;

use common::Plant;
use compliant_pivot_core::engine::Engine;
use compliant_pivot_core::modes::{Goal, GoalKind, Mode};
use compliant_pivot_core::params::Config;
use nalgebra::Isometry3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

thread_local! {
    /// Counting on this thread (a const-initialised `Cell`: no allocation, no destructor).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_cycle_allocates_nothing_in_steady_state() {
    const DT: f64 = 0.001;
    let mut plant = Plant::new(Isometry3::identity(), 0.26, 0.08, 1.1);
    let mut cfg = Config::default();
    cfg.estimator.adapt_stiffness = true;
    let mut e = Engine::new(cfg);
    let mut t = 0.0;
    for _ in 0..200 {
        e.step(&plant.sample(t));
        t += DT;
    }
    e.start_goal(Goal {
        kind: GoalKind::Pivot,
        approach: false,
        x_d: 0.2,
        theta_d: 0.3,
        f_d: -1.25,
        duration: 60.0,
    })
    .unwrap();
    // With the PR2's sensor noise from here on (the estimator is initialised),
    // independent at the grasp point as in the recording.
    plant.force_noise = 0.13;
    plant.torque_noise = 0.007;
    plant.noise_at_grasp = true;
    // Warm-up, then count: the samples are made before counting starts. Past
    // health.nis_warmup_time after the initialisation, so that the counted
    // cycles run the NIS check and the noise adaptation too (new: both start
    // only once the filter has settled).
    let warmup = ((Config::default().health.nis_warmup_time + 0.5) / DT) as usize;
    for _ in 0..warmup {
        let out = e.step(&plant.sample(t));
        plant.apply(&out.twist, DT);
        t += DT;
    }
    let samples: Vec<_> = (0..3000).map(|i| plant.sample(t + i as f64 * DT)).collect();
    ALLOCATIONS.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let mut moving = 0;
    for s in &samples {
        let out = e.step(s);
        moving += usize::from(!out.twist.is_zero());
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(e.mode(), Mode::Pivot, "{:?}", e.report());
    assert!(e.health().updates > 0, "{:?}", e.health());
    assert!(moving > 0, "the goal commanded nothing");
    assert_eq!(
        ALLOCATIONS.load(Ordering::SeqCst),
        0,
        "allocations in 3000 cycles"
    );
}
