//! The sender thread: wrenches at the rate with marked stamps, poses at 100 Hz.

use crate::clock::{marked, now_ns};
use crate::peer::ArmPubs;
use compliant_pivot::msg::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The sender: wrench per arm at `rate`, poses at 100 Hz; returns the stamps sent per arm.
pub(crate) fn sender(pubs: Vec<ArmPubs>, rate: f64, stop: Arc<AtomicBool>) -> Vec<Vec<i64>> {
    // Timer slack 1 ns: sleeps end at their deadlines, not up to 50 us late.
    // SAFETY: prctl on this thread, no pointers.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1, 0, 0, 0) };
    let mut sent: Vec<Vec<i64>> = pubs.iter().map(|_| Vec::with_capacity(1 << 16)).collect();
    let mut w = WrenchStamped::default();
    w.header.frame_id = "l_force_torque_link".into();
    let pose = |z: f64, orientation| {
        let mut p = PoseStamped::default();
        p.header.frame_id = "base_link".into();
        p.pose.position.x = 0.6;
        p.pose.position.z = z;
        p.pose.orientation = orientation;
        p
    };
    // The tool frame of a real gripper, turned by pi about y: its -x (the
    // default angle axis) along the surface's t, so theta_e = 0.
    let tool = Quaternion {
        y: 1.0,
        w: 0.0,
        ..IDENTITY
    };
    let (mut ee, mut surface) = (pose(0.9, tool), pose(0.75, IDENTITY));
    let every = ((rate / 100.0).round() as u64).max(1);
    let period = 1.0 / rate;
    let mut start = Instant::now();
    let mut k: u64 = 0;
    let mut last = 0i64;
    while !stop.load(Ordering::Relaxed) {
        let deadline = start + Duration::from_secs_f64(k as f64 * period);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        } else if now - deadline > Duration::from_millis(50) {
            // Descheduled for long: start the schedule again, no burst.
            start = now;
            k = 0;
        }
        if k.is_multiple_of(every) {
            let t = Time::from_nanos(now_ns());
            ee.header.stamp = t;
            surface.header.stamp = t;
            for p in &pubs {
                if let Some((e, s)) = &p.poses {
                    let _ = e.publish(ee.clone());
                    let _ = s.publish(surface.clone());
                }
            }
        }
        for (p, log) in pubs.iter().zip(sent.iter_mut()) {
            let mut ns = marked(now_ns());
            if ns <= last {
                ns = last + 1000;
            }
            last = ns;
            w.header.stamp = Time::from_nanos(ns);
            let _ = p.wrench.publish(w.clone());
            log.push(ns);
        }
        k += 1;
    }
    sent
}
