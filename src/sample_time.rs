//! The node's own time per wrench sample: from the sample taken off its
//! reader to its twist written (the poses drained when due, forming,
//! estimation, control, the twist's conversion and write; the state, markers and feedback
//! outputs come after the twist and are not in it), without any wait for a
//! simulated-time step. `/diagnostics` reports
//! its median, 99th percentile and maximum over each diagnostics interval,
//! like ros2_control's execution-time statistics: the part of the round trip
//! that is the node's, which an outside round-trip measurement cannot
//! separate from the scheduler's and the transport's (README "Speed").
//!
//! A fixed histogram (no allocation per sample): 0.25 µs bins up to 1 ms,
//! beyond that one overflow bin; quantiles are the upper edge of their bin.

use std::time::Duration;

/// Bin width [ns].
const BIN_NS: u64 = 250;
/// Bins below the overflow: up to 1 ms.
const BINS: usize = 4000;

/// The histogram of one interval.
#[derive(Debug, Clone)]
pub struct SampleTimes {
    bins: Box<[u32; BINS]>,
    /// Samples of 1 ms or more.
    over: u32,
    count: u32,
    max: Duration,
}

/// What an interval's histogram says [µs]; `None` without a sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    pub count: u32,
    pub p50_us: Option<f64>,
    pub p99_us: Option<f64>,
    pub max_us: Option<f64>,
}

impl Default for SampleTimes {
    fn default() -> SampleTimes {
        SampleTimes {
            bins: Box::new([0; BINS]),
            over: 0,
            count: 0,
            max: Duration::ZERO,
        }
    }
}

impl SampleTimes {
    pub fn record(&mut self, d: Duration) {
        let bin = (d.as_nanos() / u128::from(BIN_NS)) as usize;
        match self.bins.get_mut(bin) {
            Some(b) => *b = b.saturating_add(1),
            None => self.over = self.over.saturating_add(1),
        }
        self.count = self.count.saturating_add(1);
        self.max = self.max.max(d);
    }

    /// The upper edge [µs] of the bin holding the `q`-quantile (the
    /// smallest time at or below which at least `q` of the samples lie);
    /// the maximum if it falls in the overflow.
    fn quantile_us(&self, q: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let rank = (q * f64::from(self.count)).ceil().max(1.0) as u64;
        let mut below = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            below += u64::from(n);
            if below >= rank {
                let edge = (i as u64 + 1) * BIN_NS;
                return Some((edge as f64 / 1e3).min(self.max_us()));
            }
        }
        Some(self.max_us())
    }

    fn max_us(&self) -> f64 {
        self.max.as_nanos() as f64 / 1e3
    }

    pub fn summary(&self) -> Summary {
        Summary {
            count: self.count,
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            max_us: (self.count > 0).then(|| self.max_us()),
        }
    }

    /// The summary of the interval, and a new interval.
    pub fn take(&mut self) -> Summary {
        let s = self.summary();
        if self.count > 0 {
            self.bins.fill(0);
        }
        self.over = 0;
        self.count = 0;
        self.max = Duration::ZERO;
        s
    }
}

/// `WHO sample time: N P50 P99 MAX` [us] (empty quantiles as `-`): how a
/// process without `/diagnostics` (the benchmark's relay) reports an interval.
pub fn line(who: &str, s: &Summary) -> String {
    let us = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    format!(
        "{who} sample time: {} {} {} {}",
        s.count,
        us(s.p50_us),
        us(s.p99_us),
        us(s.max_us)
    )
}

/// The [`Summary`] of a [`line`], if `text` is one.
pub fn parse_line(text: &str) -> Option<Summary> {
    let (_, rest) = text.split_once(" sample time: ")?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let [n, p50, p99, max] = f.as_slice() else {
        return None;
    };
    let us = |v: &str| -> Option<Option<f64>> {
        if v == "-" {
            Some(None)
        } else {
            v.parse().ok().map(Some)
        }
    };
    Some(Summary {
        count: n.parse().ok()?,
        p50_us: us(p50)?,
        p99_us: us(p99)?,
        max_us: us(max)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn us(x: f64) -> Duration {
        Duration::from_secs_f64(x * 1e-6)
    }

    #[test]
    fn a_line_reads_back() {
        let s = Summary {
            count: 998,
            p50_us: Some(3.25),
            p99_us: Some(11.5),
            max_us: Some(61.125),
        };
        let l = line("relay", &s);
        assert_eq!(l, "relay sample time: 998 3.25 11.50 61.12");
        let back = parse_line(&l).unwrap();
        assert_eq!(back.count, 998);
        assert_eq!(back.p99_us, Some(11.5));
        assert_eq!(back.max_us, Some(61.12));
        let empty = line("relay", &Summary::default());
        assert_eq!(empty, "relay sample time: 0 - - -");
        assert_eq!(parse_line(&empty), Some(Summary::default()));
        for bad in [
            "relay: /a -> /b",
            "relay sample time: 1 2 3",
            "x sample time: a 1 2 3",
        ] {
            assert_eq!(parse_line(bad), None, "{bad}");
        }
    }

    #[test]
    fn empty_says_nothing() {
        let s = SampleTimes::default().summary();
        assert_eq!(s, Summary::default());
    }

    #[test]
    fn quantiles_are_the_upper_edge_of_their_bin_at_most_the_maximum() {
        let mut t = SampleTimes::default();
        // 98 samples of 10.1 µs, one of 20.1, one of 30.1.
        for _ in 0..98 {
            t.record(us(10.1));
        }
        t.record(us(20.1));
        t.record(us(30.1));
        let s = t.summary();
        assert_eq!(s.count, 100);
        assert_eq!(s.p50_us, Some(10.25));
        // The 99th of 100 ranked samples is the 20.1 µs one.
        assert_eq!(s.p99_us, Some(20.25));
        assert!((s.max_us.unwrap() - 30.1).abs() < 1e-6, "{s:?}");
        // One more slow sample: the 99th percentile's rank (ceil(0.99 * 101) = 100) is the 30.1.
        t.record(us(30.1));
        assert!((t.summary().p99_us.unwrap() - 30.1).abs() < 1e-6);
    }

    #[test]
    fn a_single_sample_is_every_quantile() {
        let mut t = SampleTimes::default();
        t.record(us(7.0));
        let s = t.summary();
        assert_eq!(s.count, 1);
        // The upper edge (7.25) is above the maximum: the maximum.
        assert!((s.p50_us.unwrap() - 7.0).abs() < 1e-6);
        assert!((s.p99_us.unwrap() - 7.0).abs() < 1e-6);
    }

    #[test]
    fn beyond_a_millisecond_the_maximum_stands_for_the_quantile() {
        let mut t = SampleTimes::default();
        t.record(us(5.0));
        t.record(us(2500.0));
        let s = t.summary();
        assert_eq!(s.p50_us, Some(5.25));
        assert!((s.p99_us.unwrap() - 2500.0).abs() < 1e-6);
        assert!((s.max_us.unwrap() - 2500.0).abs() < 1e-6);
        // The edge of the last bin is still a bin, not the overflow.
        let mut t = SampleTimes::default();
        t.record(Duration::from_nanos(BIN_NS * BINS as u64 - 1));
        assert_eq!(t.over, 0);
        t.record(Duration::from_nanos(BIN_NS * BINS as u64));
        assert_eq!(t.over, 1);
    }

    #[test]
    fn take_starts_a_new_interval() {
        let mut t = SampleTimes::default();
        t.record(us(100.0));
        t.record(us(3000.0));
        let first = t.take();
        assert_eq!(first.count, 2);
        assert_eq!(t.summary(), Summary::default());
        assert!(t.bins.iter().all(|&n| n == 0));
        t.record(us(2.0));
        let s = t.take();
        assert_eq!(s.count, 1);
        assert!((s.max_us.unwrap() - 2.0).abs() < 1e-6);
        assert!((s.p99_us.unwrap() - 2.0).abs() < 1e-6);
    }
}
