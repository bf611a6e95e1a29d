//! Statistics: percentiles, the median, the bootstrap interval, a window's latencies.

use std::collections::{HashMap, HashSet};

/// Nearest-rank percentile of sorted values.
fn pct(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q / 100.0 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

pub(crate) fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// Mean of `d` and a bootstrap 95 % interval of the mean (resampling the values).
pub(crate) fn bootstrap(d: &[f64], reps: usize, seed: u64) -> (f64, f64, f64) {
    if d.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let mut x = seed | 1;
    let mut next = || {
        // xorshift64*
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    let mut means: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            (0..d.len())
                .map(|_| d[(next() % d.len() as u64) as usize])
                .sum::<f64>()
                / d.len() as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    (mean, pct(&means, 2.5), pct(&means, 97.5))
}

#[derive(Debug, Clone, Default)]
pub(crate) struct Latency {
    pub(crate) sent: usize,
    pub(crate) lost: usize,
    /// Twists in the window echoing no sent wrench (the node's heartbeat after a stale wrench).
    pub(crate) other: usize,
    pub(crate) p50: f64,
    pub(crate) p99: f64,
    pub(crate) p999: f64,
    pub(crate) max: f64,
}

pub(crate) fn latency(sent: &[i64], got: &[(i64, i64)], t0: i64, t1: i64) -> Latency {
    let all: HashSet<i64> = sent.iter().copied().collect();
    let mut echo: HashMap<i64, i64> = HashMap::with_capacity(got.len());
    let mut other = 0;
    for &(stamp, recv) in got {
        if all.contains(&stamp) {
            echo.entry(stamp).or_insert(recv);
        } else if (t0..t1).contains(&stamp) {
            other += 1;
        }
    }
    let window: Vec<i64> = sent
        .iter()
        .copied()
        .filter(|s| (t0..t1).contains(s))
        .collect();
    let mut lat: Vec<f64> = window
        .iter()
        .filter_map(|s| echo.get(s).map(|r| (r - s) as f64 / 1000.0))
        .collect();
    lat.sort_by(f64::total_cmp);
    Latency {
        sent: window.len(),
        lost: window.len() - lat.len(),
        other,
        p50: pct(&lat, 50.0),
        p99: pct(&lat, 99.0),
        p999: pct(&lat, 99.9),
        max: lat.last().copied().unwrap_or(f64::NAN),
    }
}
