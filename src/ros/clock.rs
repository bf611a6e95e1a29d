//! The node's time, as rcl's ROS time: the system clock, or under
//! `use_sim_time` the last `/clock` (rosgraph_msgs/Clock). Every age, timeout,
//! rate and output stamp of the node comes from here; only the plumbing that
//! waits on DDS itself (reply holding, log throttling, the poll tick) keeps
//! the wall clock.

use crate::ros::msg::Time;
use std::ops::{Add, AddAssign};
use std::time::Duration;

/// A point of the node's time, in nanoseconds since the epoch of its clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct NodeTime(i64);

impl NodeTime {
    pub fn from_nanos(ns: i64) -> NodeTime {
        NodeTime(ns)
    }

    pub fn from_msg(t: Time) -> NodeTime {
        NodeTime(t.nanos())
    }

    pub fn msg(self) -> Time {
        Time::from_nanos(self.0)
    }

    pub fn seconds(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// `self - earlier`, zero if `earlier` is later (a clock that stepped back).
    pub fn saturating_duration_since(self, earlier: NodeTime) -> Duration {
        Duration::from_nanos(self.0.saturating_sub(earlier.0).max(0) as u64)
    }
}

impl Add<Duration> for NodeTime {
    type Output = NodeTime;
    fn add(self, d: Duration) -> NodeTime {
        NodeTime(
            self.0
                .saturating_add(d.as_nanos().min(i64::MAX as u128) as i64),
        )
    }
}

impl AddAssign<Duration> for NodeTime {
    fn add_assign(&mut self, d: Duration) {
        *self = *self + d;
    }
}

/// Which clock the node runs on, and the last `/clock` under simulated time.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    sim: bool,
    last: Option<NodeTime>,
}

impl Clock {
    pub fn new(use_sim_time: bool) -> Clock {
        Clock {
            sim: use_sim_time,
            last: None,
        }
    }

    pub fn is_sim(&self) -> bool {
        self.sim
    }

    /// Now; `None` under simulated time before the first `/clock`.
    pub fn now(&self) -> Option<NodeTime> {
        if self.sim {
            self.last
        } else {
            Some(NodeTime::from_msg(Time::now()))
        }
    }

    /// A `/clock` message (ignored on the system clock). Simulated time may go
    /// back (a simulation reset); the node takes it as it comes, as rcl does.
    pub fn on_clock(&mut self, t: Time) {
        if self.sim {
            self.last = Some(NodeTime::from_msg(t));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_time_is_the_last_clock_and_none_before_it() {
        let mut c = Clock::new(true);
        assert_eq!(c.now(), None);
        c.on_clock(Time { sec: 5, nanosec: 7 });
        assert_eq!(c.now().unwrap().msg(), Time { sec: 5, nanosec: 7 });
        let mut wall = Clock::new(false);
        wall.on_clock(Time { sec: 5, nanosec: 7 });
        assert!(
            wall.now().unwrap().seconds() > 1e9,
            "the system clock ignores /clock"
        );
    }

    #[test]
    fn durations_saturate_at_zero() {
        let a = NodeTime::from_nanos(1_000);
        let b = a + Duration::from_micros(2);
        assert_eq!(b.saturating_duration_since(a), Duration::from_nanos(2_000));
        assert_eq!(a.saturating_duration_since(b), Duration::ZERO);
    }
}
