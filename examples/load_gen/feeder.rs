//! The sender thread: wrenches at the rate with marked stamps, poses at 100 Hz;
//! to one target, or to two in turn (slices, `crate::interleave`).

use crate::clock::{marked, now_ns};
use crate::peer::ArmPubs;
use compliant_pivot::ros::msg::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Which of the targets' publishers a tick goes to: always the first, or by
/// the slice the send time falls in.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Turns {
    One,
    /// Slices of `slice_ns` from `t0_ns` [wall clock], target `ORDER[j % 4]`
    /// in slice `j` (ABBA: a linear drift of the machine cancels over two pairs).
    Slices {
        t0_ns: i64,
        slice_ns: i64,
    },
}

/// The ABBA order of the slices: target index of slice `j`.
pub(crate) const ORDER: [usize; 4] = [0, 1, 1, 0];

impl Turns {
    /// The target of a tick at `now_ns`.
    pub(crate) fn target(self, now_ns: i64) -> usize {
        match self {
            Turns::One => 0,
            Turns::Slices { t0_ns, slice_ns } => {
                let j = (now_ns - t0_ns).max(0) / slice_ns;
                ORDER[(j % 4) as usize]
            }
        }
    }
}

/// The stamps the sender sent, per target, per arm.
pub(crate) type Sent = Vec<Vec<Vec<i64>>>;

/// The sender: wrench per arm at `rate` and poses at 100 Hz, to the target
/// `turns` gives each tick (`sets[i]`: target i's publishers); returns the
/// stamps sent per target, per arm. A target's turn begins with its poses,
/// so its first wrench has fresh ones.
pub(crate) fn sender(
    sets: Vec<Vec<ArmPubs>>,
    rate: f64,
    turns: Turns,
    stop: Arc<AtomicBool>,
) -> Sent {
    // Timer slack 1 ns: sleeps end at their deadlines, not up to 50 us late.
    // SAFETY: prctl on this thread, no pointers.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1, 0, 0, 0) };
    let mut sent: Sent = sets
        .iter()
        .map(|pubs| pubs.iter().map(|_| Vec::with_capacity(1 << 16)).collect())
        .collect();
    let mut w = WrenchStamped::default();
    w.header.frame_id = "l_force_torque_link".into();
    let (mut ee, mut surface) = poses();
    let every = ((rate / 100.0).round() as u64).max(1);
    let period = 1.0 / rate;
    let mut start = Instant::now();
    let mut k: u64 = 0;
    let mut last = 0i64;
    let mut previous = usize::MAX;
    while !stop.load(Ordering::Relaxed) {
        wait_for_tick(&mut start, &mut k, period);
        let target = turns.target(now_ns());
        let (pubs, sent) = (&sets[target], &mut sent[target]);
        if k.is_multiple_of(every) || target != previous {
            previous = target;
            send_poses(pubs, &mut ee, &mut surface);
        }
        send_wrenches(pubs, sent, &mut w, &mut last);
        k += 1;
    }
    sent
}

/// The end effector's and the surface's poses (`base_link`, x 0.6 m, z 0.9
/// and 0.75 m), unstamped.
fn poses() -> (PoseStamped, PoseStamped) {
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
    (pose(0.9, tool), pose(0.75, IDENTITY))
}

/// Sleep until tick `k`'s deadline, `k` periods [s] after `start`; when
/// over 50 ms late (descheduled for long), start the schedule again at now.
fn wait_for_tick(start: &mut Instant, k: &mut u64, period: f64) {
    let deadline = *start + Duration::from_secs_f64(*k as f64 * period);
    let now = Instant::now();
    if deadline > now {
        std::thread::sleep(deadline - now);
    } else if now - deadline > Duration::from_millis(50) {
        // Descheduled for long: start the schedule again, no burst.
        *start = now;
        *k = 0;
    }
}

/// Both poses to every arm of a target that takes them, stamped now.
fn send_poses(pubs: &[ArmPubs], ee: &mut PoseStamped, surface: &mut PoseStamped) {
    let t = Time::from_nanos(now_ns());
    ee.header.stamp = t;
    surface.header.stamp = t;
    for p in pubs {
        if let Some((e, s)) = &p.poses {
            let _ = e.publish(ee.clone());
            let _ = s.publish(surface.clone());
        }
    }
}

/// A wrench to every arm of a target, each stamped with its marked send time
/// (at least 1 us after the `last` stamp), logged per arm in `sent`.
fn send_wrenches(pubs: &[ArmPubs], sent: &mut [Vec<i64>], w: &mut WrenchStamped, last: &mut i64) {
    for (p, log) in pubs.iter().zip(sent.iter_mut()) {
        let mut ns = marked(now_ns());
        if ns <= *last {
            ns = *last + 1000;
        }
        *last = ns;
        w.header.stamp = Time::from_nanos(ns);
        let _ = p.wrench.publish(w.clone());
        log.push(ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_take_turns_abba() {
        let t = Turns::Slices {
            t0_ns: 1000,
            slice_ns: 10,
        };
        let at = |ns| t.target(ns);
        let seq: Vec<usize> = (0..8).map(|j| at(1000 + 10 * j + 5)).collect();
        assert_eq!(seq, [0, 1, 1, 0, 0, 1, 1, 0]);
        assert_eq!(at(1009), 0);
        assert_eq!(at(1010), 1, "a slice begins at its boundary");
        assert_eq!(at(0), 0, "before the start: the first slice's");
        assert_eq!(Turns::One.target(1015), 0);
    }
}
