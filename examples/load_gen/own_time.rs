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
    let closed = inside.get(1..)?;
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
