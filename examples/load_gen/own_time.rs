//! A target's own time per sample (taken to twist written) over a window:
//! the node's from its `/diagnostics`, the relay's from its stderr lines
//! (`compliant_pivot::sample_time`), both one summary per second.

use crate::stats::median;
use compliant_pivot::sample_time::Summary;

/// Over a window's one-second intervals [us].
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct WindowTimes {
    pub(crate) intervals: usize,
    /// Median over the intervals of each interval's median.
    pub(crate) p50: f64,
    /// Median and largest over the intervals of each interval's 99th percentile.
    pub(crate) p99: f64,
    pub(crate) p99_worst: f64,
    /// The longest sample.
    pub(crate) max: f64,
}

/// Over the intervals whose summaries are stamped (by their end) inside
/// `[t0, t1]`, the first left out: it began before the window.
pub(crate) fn over_window(stamped: &[(i64, Summary)], t0: i64, t1: i64) -> Option<WindowTimes> {
    let inside: Vec<&Summary> = stamped
        .iter()
        .filter(|(t, _)| (t0..=t1).contains(t))
        .map(|(_, s)| s)
        .collect();
    over(inside.get(1..)?)
}

/// Over the one-second intervals wholly inside `[t0, t1]`: stamped (by
/// their end) a second or more after `t0`. For a slice of an interleaved
/// run, where the target sits idle outside its slices.
pub(crate) fn over_slice(stamped: &[(i64, Summary)], t0: i64, t1: i64) -> Option<WindowTimes> {
    let closed: Vec<&Summary> = stamped
        .iter()
        .filter(|(t, _)| (t0 + 1_000_000_000..=t1).contains(t))
        .map(|(_, s)| s)
        .collect();
    over(&closed)
}

fn over(closed: &[&Summary]) -> Option<WindowTimes> {
    let p50: Vec<f64> = closed.iter().filter_map(|s| s.p50_us).collect();
    let p99: Vec<f64> = closed.iter().filter_map(|s| s.p99_us).collect();
    let max = closed
        .iter()
        .filter_map(|s| s.max_us)
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))?;
    if p50.is_empty() || p99.is_empty() {
        return None;
    }
    let p99_worst = p99.iter().copied().fold(f64::MIN, f64::max);
    Some(WindowTimes {
        intervals: p99.len(),
        p50: median(&p50),
        p99: median(&p99),
        p99_worst,
        max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(p99: f64) -> Summary {
        Summary {
            count: 1000,
            p50_us: Some(p99 / 2.0),
            p99_us: Some(p99),
            max_us: Some(2.0 * p99),
        }
    }

    #[test]
    fn a_slice_keeps_the_intervals_wholly_inside_it() {
        let s = 1_000_000_000;
        let stamped = [
            (10 * s, at(10.0)),
            (11 * s, at(20.0)),
            (12 * s, at(30.0)),
            (13 * s, at(40.0)),
        ];
        // [10.5, 12.9] s: only the interval ending at 12 s began after 10.5 s.
        let w = over_slice(&stamped, 10 * s + s / 2, 12 * s + 9 * s / 10).unwrap();
        assert_eq!((w.intervals, w.p99, w.max), (1, 30.0, 60.0));
        // [10, 13] s: the ones ending at 11, 12 and 13 s.
        let w = over_slice(&stamped, 10 * s, 13 * s).unwrap();
        assert_eq!((w.intervals, w.p99, w.p99_worst), (3, 30.0, 40.0));
        assert!(over_slice(&stamped, 10 * s + 1, 11 * s + s / 2).is_none());
        // A sequential window leaves out its first interval instead.
        let w = over_window(&stamped, 10 * s, 13 * s).unwrap();
        assert_eq!((w.intervals, w.p99), (3, 30.0));
    }
}
