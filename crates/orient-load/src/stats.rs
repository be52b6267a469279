//! Measurement: HDR latency histograms (µs), per-window timelines for the plot,
//! rejection tallies, and the harness's own CPU use.

use std::collections::BTreeMap;
use std::time::Duration;

use hdrhistogram::Histogram;
use serde::Serialize;

/// Highest latency recorded, µs (longer ones are clamped to it): 10 minutes.
const MAX_US: u64 = 600_000_000;

/// Width of one timeline window, s.
pub const WINDOW_S: f64 = 0.5;

/// A new latency histogram, µs, 3 significant figures.
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_US, 3).expect("static bounds are valid")
}

/// Records `d` (µs, at least 1) into `h`.
pub fn record(h: &mut Histogram<u64>, d: Duration) {
    let us = (d.as_micros() as u64).clamp(1, MAX_US);
    // Cannot fail: the value is clamped into the histogram's range.
    let _ = h.record(us);
}

/// Percentiles of one histogram, µs.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Summary {
    /// Observations.
    pub count: u64,
    /// µs.
    pub min: u64,
    /// µs.
    pub mean: f64,
    /// µs.
    pub p50: u64,
    /// µs.
    pub p90: u64,
    /// µs.
    pub p99: u64,
    /// µs.
    pub p999: u64,
    /// µs.
    pub max: u64,
}

impl Summary {
    /// The figures of `h` (all zero when it is empty).
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            count: h.len(),
            min: h.min(),
            mean: h.mean(),
            p50: h.value_at_quantile(0.50),
            p90: h.value_at_quantile(0.90),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
        }
    }
}

/// What one sender or reader task measured; merged at the end.
#[derive(Debug)]
pub struct TaskStats {
    /// Request latency: sent → response read.
    pub latency: Histogram<u64>,
    /// Latency from the batch's scheduled time (paced runs): includes time spent
    /// waiting behind a slow previous request, i.e. corrected for coordinated
    /// omission.
    pub latency_from_schedule: Histogram<u64>,
    /// Sample sent → visible in `GET attitude`.
    pub freshness: Histogram<u64>,
    /// Request latency per timeline window.
    pub windows: Vec<Histogram<u64>>,
    /// Rejected samples by reason (`"409 out_of_order"`, `"transport timeout"`, …).
    pub rejected_by_reason: BTreeMap<String, u64>,
}

impl Default for TaskStats {
    fn default() -> Self {
        Self {
            latency: histogram(),
            latency_from_schedule: histogram(),
            freshness: histogram(),
            windows: Vec::new(),
            rejected_by_reason: BTreeMap::new(),
        }
    }
}

impl TaskStats {
    /// Records a request's latency at `elapsed` into the run.
    pub fn request(&mut self, elapsed: Duration, latency: Duration) {
        record(&mut self.latency, latency);
        let w = (elapsed.as_secs_f64() / WINDOW_S) as usize;
        while self.windows.len() <= w {
            self.windows
                .push(Histogram::new_with_bounds(1, MAX_US, 2).expect("static bounds are valid"));
        }
        record(&mut self.windows[w], latency);
    }

    /// Adds `other` into `self`.
    pub fn merge(&mut self, other: &TaskStats) {
        // `add` fails only on incompatible bounds; all histograms share them.
        let _ = self.latency.add(&other.latency);
        let _ = self.latency_from_schedule.add(&other.latency_from_schedule);
        let _ = self.freshness.add(&other.freshness);
        for (i, w) in other.windows.iter().enumerate() {
            if i < self.windows.len() {
                let _ = self.windows[i].add(w);
            } else {
                self.windows.push(w.clone());
            }
        }
        for (k, v) in &other.rejected_by_reason {
            *self.rejected_by_reason.entry(k.clone()).or_default() += v;
        }
    }
}

/// One timeline window, for the JSON report and the plot.
#[derive(Debug, Clone, Serialize)]
pub struct Window {
    /// Window start, s since the run began.
    pub t_s: f64,
    /// Requests answered in the window.
    pub requests: u64,
    /// µs.
    pub latency_p50_us: u64,
    /// µs.
    pub latency_p99_us: u64,
    /// µs.
    pub latency_max_us: u64,
}

/// The timeline of merged window histograms.
pub fn timeline(windows: &[Histogram<u64>]) -> Vec<Window> {
    windows
        .iter()
        .enumerate()
        .map(|(i, h)| {
            let s = Summary::of(h);
            Window {
                t_s: i as f64 * WINDOW_S,
                requests: s.count,
                latency_p50_us: s.p50,
                latency_p99_us: s.p99,
                latency_max_us: s.max,
            }
        })
        .collect()
}

/// CPU time of this process and of the whole machine, from `/proc` (Linux).
#[derive(Debug, Clone, Copy, Default)]
pub struct CpuSample {
    /// This process, user mode, s.
    pub user_s: f64,
    /// This process, kernel mode, s.
    pub system_s: f64,
    /// All CPUs: busy and total jiffies (from `/proc/stat`'s `cpu` line).
    pub machine_busy: u64,
    /// All CPUs, total jiffies.
    pub machine_total: u64,
}

/// `/proc` reports times in USER_HZ ticks, which Linux fixes at 100 for
/// user space whatever the kernel's HZ.
const USER_HZ: f64 = 100.0;

impl CpuSample {
    /// Reads `/proc/self/stat` and `/proc/stat`; zeros where unavailable.
    pub fn now() -> Self {
        let mut s = Self::default();
        if let Ok(stat) = std::fs::read_to_string("/proc/self/stat") {
            // Fields after the parenthesised command name (which may hold spaces):
            // state is field 3, utime field 14, stime field 15.
            if let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) {
                let f: Vec<&str> = rest.split_whitespace().collect();
                let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
                s.user_s = tick(11) / USER_HZ;
                s.system_s = tick(12) / USER_HZ;
            }
        }
        if let Ok(stat) = std::fs::read_to_string("/proc/stat")
            && let Some(line) = stat.lines().find(|l| l.starts_with("cpu "))
        {
            let v: Vec<u64> = line
                .split_whitespace()
                .skip(1)
                .filter_map(|x| x.parse().ok())
                .collect();
            // user nice system idle iowait irq softirq steal (guest is inside user).
            let total: u64 = v.iter().take(8).sum();
            let idle = v.get(3).copied().unwrap_or(0) + v.get(4).copied().unwrap_or(0);
            s.machine_total = total;
            s.machine_busy = total.saturating_sub(idle);
        }
        s
    }
}

/// CPU figures of a run.
#[derive(Debug, Clone, Serialize)]
pub struct CpuReport {
    /// Harness, user mode, s.
    pub harness_user_s: f64,
    /// Harness, kernel mode, s.
    pub harness_system_s: f64,
    /// Harness CPU time / wall time (1.0 = one core fully busy).
    pub harness_cores: f64,
    /// Busy fraction of the whole machine over the run (all processes, all CPUs).
    pub machine_busy_fraction: f64,
    /// CPUs available to this process.
    pub cpus: usize,
}

impl CpuReport {
    /// From two samples `wall` apart.
    pub fn between(a: &CpuSample, b: &CpuSample, wall: Duration) -> Self {
        let user = b.user_s - a.user_s;
        let sys = b.system_s - a.system_s;
        let total = b.machine_total.saturating_sub(a.machine_total);
        Self {
            harness_user_s: user,
            harness_system_s: sys,
            harness_cores: (user + sys) / wall.as_secs_f64().max(1e-9),
            machine_busy_fraction: if total == 0 {
                0.0
            } else {
                b.machine_busy.saturating_sub(a.machine_busy) as f64 / total as f64
            },
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_percentiles_are_ordered() {
        let mut h = histogram();
        for us in 1..=10_000u64 {
            record(&mut h, Duration::from_micros(us));
        }
        let s = Summary::of(&h);
        assert_eq!(s.count, 10_000);
        assert!(
            s.min <= s.p50
                && s.p50 <= s.p90
                && s.p90 <= s.p99
                && s.p99 <= s.p999
                && s.p999 <= s.max
        );
        assert!((s.p50 as i64 - 5000).abs() < 10, "{s:?}");
    }

    #[test]
    fn merge_adds_counts_and_windows() {
        let mut a = TaskStats::default();
        let mut b = TaskStats::default();
        a.request(Duration::from_millis(100), Duration::from_micros(50));
        b.request(Duration::from_millis(1600), Duration::from_micros(70));
        b.rejected_by_reason.insert("409 out_of_order".into(), 3);
        a.merge(&b);
        assert_eq!(a.latency.len(), 2);
        let t = timeline(&a.windows);
        assert_eq!(t.len(), 4);
        assert_eq!((t[0].requests, t[3].requests), (1, 1));
        assert_eq!(a.rejected_by_reason["409 out_of_order"], 3);
    }

    #[test]
    fn cpu_of_this_process_is_readable() {
        let a = CpuSample::now();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        let b = CpuSample::now();
        assert!(b.user_s + b.system_s >= a.user_s + a.system_s);
        assert!(b.machine_total >= a.machine_total);
    }
}
