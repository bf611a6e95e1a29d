//! Under simulated time, a wrench sample is processed with the `/clock` tick
//! and the poses of its own step.
//!
//! DDS orders samples per writer only: a simulator that publishes, at one
//! step, `/clock`, the poses and then the wrench, can have the wrench reach
//! the node first. The node would then use the previous step's pose and
//! clock, and a lock-step run would not repeat bit for bit. So under
//! `use_sim_time` each stream's stamp grid is learned (its last stamp and the
//! interval to the one before), and a wrench stamped `t` waits, a bounded
//! wall time (`timeouts.sim_sync`), while a stream's next stamp
//! `last + interval` is at or before `t` and not here yet, much as a tf2
//! message filter holds a message until its transform arrives. A stream that
//! misses [`MAX_MISSES`] waits in a row is not on the wrench's grid (a pose
//! stamped off the step, a slower clock): it is not waited for again.
//!
//! Pure bookkeeping, no DDS and no wall clock: the event loop polls.

/// The streams a wrench waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Clock,
    EePose,
    SurfacePose,
}

impl Stream {
    pub const ALL: [Stream; 3] = [Stream::Clock, Stream::EePose, Stream::SurfacePose];

    pub fn label(self) -> &'static str {
        match self {
            Stream::Clock => "/clock",
            Stream::EePose => "ee pose",
            Stream::SurfacePose => "surface pose",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Consecutive timed-out waits after which a stream is not waited for again.
pub const MAX_MISSES: u32 = 3;

#[derive(Debug, Default, Clone, Copy)]
struct Track {
    last: Option<i64>,
    interval: Option<i64>,
    misses: u32,
}

impl Track {
    /// The next stamp is due at or before `t` [ns] and has not come.
    fn due(&self, t: i64) -> bool {
        match (self.last, self.interval) {
            (Some(last), Some(dt)) => self.misses < MAX_MISSES && last.saturating_add(dt) <= t,
            _ => false,
        }
    }
}

/// The stamp grids of the streams a wrench waits for, and the count of waits
/// that timed out.
#[derive(Debug, Default, Clone)]
pub struct StampSync {
    tracks: [Track; 3],
    /// Waits that ended on the time bound.
    pub timeouts: u64,
}

impl StampSync {
    /// A sample of `stream` stamped `stamp` [ns] arrived. A repeated stamp
    /// (the `/clock` held before a simulation starts) teaches nothing; one
    /// that goes back (a simulation reset) starts the grid again.
    pub fn seen(&mut self, stream: Stream, stamp: i64) {
        let tr = &mut self.tracks[stream.index()];
        match tr.last {
            Some(last) if stamp == last => {}
            Some(last) if stamp > last => {
                tr.interval = Some(stamp - last);
                tr.last = Some(stamp);
            }
            _ => {
                *tr = Track {
                    last: Some(stamp),
                    ..Track::default()
                }
            }
        }
    }

    /// The first stream whose sample for a wrench stamped `t` [ns] is due and
    /// not here.
    pub fn pending(&self, t: i64) -> Option<Stream> {
        Stream::ALL
            .into_iter()
            .find(|s| self.tracks[s.index()].due(t))
    }

    /// Every due stream came for the wrench stamped `t`: their misses are forgiven.
    pub fn settled(&mut self) {
        for tr in &mut self.tracks {
            tr.misses = 0;
        }
    }

    /// The wait for the wrench stamped `t` [ns] ended on its time bound: each
    /// stream still due counts a miss. Returns the streams that reached
    /// [`MAX_MISSES`] now (not waited for again).
    pub fn timed_out(&mut self, t: i64) -> Vec<Stream> {
        self.timeouts += 1;
        let mut dropped = Vec::new();
        for s in Stream::ALL {
            let tr = &mut self.tracks[s.index()];
            if tr.due(t) {
                tr.misses += 1;
                if tr.misses == MAX_MISSES {
                    dropped.push(s);
                }
            }
        }
        dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn nothing_is_due_before_a_stream_has_an_interval() {
        let mut s = StampSync::default();
        assert_eq!(s.pending(5 * MS), None);
        s.seen(Stream::EePose, MS);
        assert_eq!(s.pending(5 * MS), None);
        // A repeated stamp (the clock held at the start) teaches no interval.
        s.seen(Stream::Clock, MS);
        s.seen(Stream::Clock, MS);
        assert_eq!(s.pending(5 * MS), None);
    }

    #[test]
    fn a_stamp_that_goes_back_starts_the_grid_again() {
        let mut s = StampSync::default();
        s.seen(Stream::Clock, 10 * MS);
        s.seen(Stream::Clock, 11 * MS);
        assert_eq!(s.pending(12 * MS), Some(Stream::Clock));
        s.seen(Stream::Clock, MS);
        assert_eq!(s.pending(12 * MS), None, "no interval after the reset");
        s.seen(Stream::Clock, 2 * MS);
        assert_eq!(s.pending(3 * MS), Some(Stream::Clock));
    }

    #[test]
    fn the_next_stamp_on_the_grid_is_due_at_and_after_it() {
        let mut s = StampSync::default();
        s.seen(Stream::EePose, MS);
        s.seen(Stream::EePose, 2 * MS);
        assert_eq!(s.pending(2 * MS), None, "this step's pose is here");
        assert_eq!(s.pending(3 * MS - 1), None, "the next is not due yet");
        assert_eq!(s.pending(3 * MS), Some(Stream::EePose));
        s.seen(Stream::EePose, 3 * MS);
        assert_eq!(s.pending(3 * MS), None);
    }

    #[test]
    fn a_slow_stream_is_due_only_on_its_own_steps() {
        // A tag every 50 steps: a wrench in between does not wait for it.
        let mut s = StampSync::default();
        s.seen(Stream::SurfacePose, 0);
        s.seen(Stream::SurfacePose, 50 * MS);
        for k in 51..100 {
            assert_eq!(s.pending(k * MS), None, "step {k}");
        }
        assert_eq!(s.pending(100 * MS), Some(Stream::SurfacePose));
    }

    #[test]
    fn a_stream_off_the_grid_is_dropped_after_max_misses_in_a_row() {
        // Poses stamped half a step before the wrench: always "due", never coming.
        let mut s = StampSync::default();
        s.seen(Stream::EePose, MS / 2);
        s.seen(Stream::EePose, 3 * MS / 2);
        for k in 1..MAX_MISSES {
            assert_eq!(s.pending(3 * MS), Some(Stream::EePose));
            assert!(s.timed_out(3 * MS).is_empty(), "miss {k}");
        }
        assert_eq!(s.timed_out(3 * MS), vec![Stream::EePose]);
        assert_eq!(s.pending(3 * MS), None);
        assert_eq!(s.timeouts, u64::from(MAX_MISSES));
    }

    #[test]
    fn a_stream_that_comes_again_is_forgiven_its_misses() {
        let mut s = StampSync::default();
        s.seen(Stream::Clock, MS);
        s.seen(Stream::Clock, 2 * MS);
        for _ in 1..MAX_MISSES {
            s.timed_out(3 * MS);
        }
        s.seen(Stream::Clock, 3 * MS);
        s.settled();
        assert_eq!(s.pending(4 * MS), Some(Stream::Clock), "still waited for");
        assert!(s.timed_out(4 * MS).is_empty(), "the count started again");
    }
}
