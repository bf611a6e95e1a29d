//! Where the time of a sample goes, for the latency benchmark
//! (`examples/load_gen/ --phases`; README "Speed"): its arrival (from the
//! send time in the wrench's stamp to its take, on the wall clock: the peer's
//! write, the DDS thread's receive and the loop's wake-up; meaningful when the
//! peer stamps the send time on this machine, as `load_gen` does), and the
//! own time (`crate::sample_time`) split into the inputs (from the wrench taken to the
//! step: the pose sweep when due, the clock), the step (the per-sample path up
//! to the twist's write: forming, the engine, the twist's conversion) and the
//! write of the twist (serialisation, RustDDS's admission, the doorbell that
//! wakes its event-loop thread); and whether the thread lost its core during
//! the write, from its own context-switch counts (`getrusage(RUSAGE_THREAD)`):
//! an involuntary switch is a preemption, a voluntary one a wait (a lock).
//!
//! Built only with the cargo feature `sample-phases`, in the node and in the
//! benchmark's relay alike: without it [`ENABLED`] is false and the probes
//! compile to nothing (two `getrusage` calls per sample are not for a
//! production loop). The summary goes to stderr once, at exit, as one
//! [`line`].

use crate::sample_time::{SampleTimes, Summary};
use std::time::{Duration, Instant};

/// Built with the `sample-phases` feature.
pub const ENABLED: bool = cfg!(feature = "sample-phases");

/// The calling thread's context switches so far: (voluntary, involuntary).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Switches {
    pub voluntary: i64,
    pub involuntary: i64,
}

impl Switches {
    /// This thread's counts (zero where the kernel cannot tell them).
    pub fn now() -> Switches {
        // SAFETY: getrusage fills the zeroed struct we own; RUSAGE_THREAD
        // is Linux's, which the node targets.
        let mut r: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut r) } != 0 {
            return Switches::default();
        }
        Switches {
            voluntary: r.ru_nvcsw,
            involuntary: r.ru_nivcsw,
        }
    }
}

/// One sample's phases [durations], and the switches during its write.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// From the send stamp to the take (`None`: the stamp is not a send
    /// time on this clock, e.g. zero or ahead).
    pub arrival: Option<Duration>,
    pub inputs: Duration,
    pub step: Duration,
    pub write: Duration,
    pub during_write: Switches,
}

/// The histograms of [`Phases`] (80 kB: made at the first sample counted,
/// so a build without the feature never holds them).
#[derive(Debug, Clone, Default)]
struct Histograms {
    arrival: SampleTimes,
    inputs: SampleTimes,
    step: SampleTimes,
    write: SampleTimes,
    /// Writes during which the thread was preempted (an involuntary switch).
    write_preempted: SampleTimes,
    /// Writes with no switch at all.
    write_alone: SampleTimes,
}

/// The phases of every sample timed since start.
#[derive(Debug, Clone, Default)]
pub struct Phases {
    h: Option<Box<Histograms>>,
    writes: u64,
    preempted: u64,
    waited: u64,
    /// The sample being timed: taken, its arrival, step start, write start.
    taken: Option<Instant>,
    arrival: Option<Duration>,
    step_start: Option<Instant>,
    write_start: Option<(Instant, Switches)>,
}

impl Phases {
    /// Count one sample.
    pub fn record(&mut self, s: &Sample) {
        let h = self.h.get_or_insert_with(Default::default);
        if let Some(a) = s.arrival {
            h.arrival.record(a);
        }
        h.inputs.record(s.inputs);
        h.step.record(s.step);
        h.write.record(s.write);
        self.writes += 1;
        if s.during_write.involuntary > 0 {
            self.preempted += 1;
            h.write_preempted.record(s.write);
        }
        if s.during_write.voluntary > 0 {
            self.waited += 1;
        }
        if s.during_write == Switches::default() {
            h.write_alone.record(s.write);
        }
    }

    /// Probe: the wrench stamped `sent_ns` [ns since the epoch] was taken at
    /// `taken`.
    pub fn taken(&mut self, taken: Instant, sent_ns: i64) {
        if ENABLED {
            self.taken = Some(taken);
            self.arrival = arrival(wall_ns(), sent_ns);
            self.step_start = None;
            self.write_start = None;
        }
    }

    /// Probe: the step starts (the inputs are in).
    pub fn step_starts(&mut self) {
        if ENABLED && self.taken.is_some() {
            self.step_start = Some(Instant::now());
        }
    }

    /// Probe: the twist's write starts.
    pub fn write_starts(&mut self) {
        if ENABLED && self.taken.is_some() {
            self.write_start = Some((Instant::now(), Switches::now()));
        }
    }

    /// Probe: the twist is written; the sample is counted if it was timed
    /// from its take (a heartbeat's or a fault's zero twist is not).
    pub fn write_ends(&mut self) {
        if !ENABLED {
            return;
        }
        let (Some(taken), Some((w0, c0))) = (self.taken.take(), self.write_start.take()) else {
            return;
        };
        let (c1, end) = (Switches::now(), Instant::now());
        let step0 = self.step_start.take().unwrap_or(taken).max(taken).min(w0);
        let arrival = self.arrival.take();
        self.record(&Sample {
            arrival,
            inputs: step0.saturating_duration_since(taken),
            step: w0.saturating_duration_since(step0),
            write: end.saturating_duration_since(w0),
            during_write: Switches {
                voluntary: c1.voluntary - c0.voluntary,
                involuntary: c1.involuntary - c0.involuntary,
            },
        });
    }
}

/// The wall clock [ns since the epoch].
fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

/// From a send stamp `sent_ns` to `now_ns`: `None` unless it is a past time
/// within a second (a zero or simulated stamp is no send time).
fn arrival(now_ns: i64, sent_ns: i64) -> Option<Duration> {
    let d = now_ns.checked_sub(sent_ns)?;
    (0..1_000_000_000)
        .contains(&d)
        .then(|| Duration::from_nanos(d as u64))
}

/// `WHO sample phases: writes N preempted K (P %) waited W | arrival .. | inputs .. | step .. | write .. | write preempted .. | write alone ..`,
/// each phase as `p50/p99/max` [µs] (`-` without a sample).
pub fn line(who: &str, p: &Phases) -> String {
    let q = |s: Summary| {
        let us = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        format!("{}/{}/{}", us(s.p50_us), us(s.p99_us), us(s.max_us))
    };
    let share = if p.writes > 0 {
        100.0 * p.preempted as f64 / p.writes as f64
    } else {
        0.0
    };
    let empty = Histograms::default();
    let h = p.h.as_deref().unwrap_or(&empty);
    format!(
        "{who} sample phases: writes {} preempted {} ({share:.1} %) waited {} | arrival {} ({} samples) | inputs {} | step {} | write {} | write preempted {} ({} samples) | write alone {} ({} samples) [us p50/p99/max]",
        p.writes,
        p.preempted,
        p.waited,
        q(h.arrival.summary()),
        h.arrival.summary().count,
        q(h.inputs.summary()),
        q(h.step.summary()),
        q(h.write.summary()),
        q(h.write_preempted.summary()),
        h.write_preempted.summary().count,
        q(h.write_alone.summary()),
        h.write_alone.summary().count,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn us(x: u64) -> Duration {
        Duration::from_micros(x)
    }

    fn sample(write: u64, voluntary: i64, involuntary: i64) -> Sample {
        Sample {
            arrival: (write != 30).then(|| us(100 + write)),
            inputs: us(1),
            step: us(4),
            write: us(write),
            during_write: Switches {
                voluntary,
                involuntary,
            },
        }
    }

    #[test]
    fn preempted_and_waited_writes_are_told_apart() {
        let mut p = Phases::default();
        p.record(&sample(9, 0, 0));
        p.record(&sample(10, 0, 0));
        p.record(&sample(60, 0, 1));
        p.record(&sample(80, 1, 2));
        p.record(&sample(30, 1, 0));
        let l = line("node", &p);
        assert!(
            l.starts_with("node sample phases: writes 5 preempted 2 (40.0 %) waited 2 | "),
            "{l}"
        );
        // The preempted writes: 60 and 80 µs; alone: 9 and 10 µs (a
        // quantile is the upper edge of its 0.25 µs bin, at most the maximum).
        assert!(
            l.contains("| write preempted 60.25/80.00/80.00 (2 samples) |"),
            "{l}"
        );
        assert!(
            l.contains("| write alone 9.25/10.00/10.00 (2 samples) ["),
            "{l}"
        );
        assert!(
            l.contains("| arrival 110.25/180.00/180.00 (4 samples) | inputs 1.00/1.00/1.00 | step 4.00/4.00/4.00 |"),
            "{l}"
        );
        assert!(l.contains("| write 30.25/80.00/80.00 |"), "{l}");
    }

    #[test]
    fn nothing_timed_says_so() {
        let l = line("relay", &Phases::default());
        assert!(
            l.starts_with(
                "relay sample phases: writes 0 preempted 0 (0.0 %) waited 0 | arrival -/-/- (0 samples) | inputs -/-/- |"
            ),
            "{l}"
        );
    }

    #[test]
    fn an_arrival_is_a_past_send_time_within_a_second() {
        let s = 1_000_000_000;
        assert_eq!(arrival(5 * s, 5 * s - 250), Some(Duration::from_nanos(250)));
        assert_eq!(arrival(5 * s, 5 * s), Some(Duration::ZERO));
        assert_eq!(
            arrival(5 * s, 4 * s + 1),
            Some(Duration::from_nanos(s as u64 - 1))
        );
        assert_eq!(arrival(5 * s, 4 * s), None, "a second old: no send time");
        assert_eq!(arrival(5 * s, 5 * s + 1), None, "ahead");
        assert_eq!(arrival(5 * s, 0), None, "no stamp");
        assert_eq!(arrival(i64::MIN, i64::MAX), None);
    }

    #[test]
    fn a_sleep_is_a_voluntary_switch() {
        let a = Switches::now();
        std::thread::sleep(Duration::from_millis(2));
        let b = Switches::now();
        assert!(b.voluntary > a.voluntary, "{a:?} -> {b:?}");
        assert!(b.involuntary >= a.involuntary);
    }

    #[test]
    fn the_probes_do_nothing_without_the_feature() {
        let mut p = Phases::default();
        p.taken(Instant::now(), wall_ns());
        p.step_starts();
        p.write_starts();
        p.write_ends();
        // A write without a take is never counted.
        p.write_starts();
        p.write_ends();
        let expect = if ENABLED { 1 } else { 0 };
        assert_eq!(p.writes, expect);
        assert_eq!(p.h.is_some(), ENABLED, "the histograms only once counted");
    }
}
