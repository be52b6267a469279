//! The run's report: every figure as a serialisable struct (`--json FILE`), and
//! the human-readable summary table printed at the end.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use crate::scrape::DaemonFigures;
use crate::stats::{CpuReport, Summary, Window};
use crate::verify::StreamCheck;

/// The run as configured (echoed into the report so a result can be reproduced).
#[derive(Debug, Clone, Serialize)]
pub struct RunConfig {
    /// Daemon base URL.
    pub url: String,
    /// `http`.
    pub transport: String,
    /// `json` or `protobuf`.
    pub encoding: String,
    /// N.
    pub streams: usize,
    /// R, Hz (synthetic motions).
    pub rate_hz: f64,
    /// B.
    pub batch: usize,
    /// `constant`, `ramp`, `coning`, `replay`.
    pub motion: String,
    /// Replay file, if any.
    pub replay: Option<String>,
    /// Target samples/s over all streams; `null` = as fast as possible.
    pub target_samples_per_s: Option<f64>,
    /// Wall-clock limit, s.
    pub duration_s: Option<f64>,
    /// Samples per stream limit.
    pub samples_per_stream: Option<u64>,
    /// K.
    pub connections: usize,
    /// Streams watched for freshness.
    pub freshness_streams: usize,
    /// Integrator assumed by the harness.
    pub integrator: String,
    /// Integrator configured on the daemon.
    pub daemon_integrator: String,
    /// Jitter fraction.
    pub jitter: f64,
    /// `--inject-invalid-every`.
    pub inject_invalid_every: u64,
    /// `--inject-wrong-truth`.
    pub inject_wrong_truth: bool,
}

/// Sample counts and rates.
#[derive(Debug, Clone, Serialize)]
pub struct SampleFigures {
    /// Samples sent (including deliberately invalid ones).
    pub sent: u64,
    /// Samples the daemon acknowledged.
    pub accepted: u64,
    /// Samples in rejected batches (`sent − accepted`).
    pub rejected: u64,
    /// Of the rejected, those in deliberately invalid batches.
    pub rejected_expected: u64,
    /// `sent / elapsed_s`.
    pub offered_per_s: f64,
    /// `accepted / elapsed_s`.
    pub accepted_per_s: f64,
    /// The target, if paced.
    pub target_per_s: Option<f64>,
}

/// Request counts.
#[derive(Debug, Clone, Serialize)]
pub struct RequestFigures {
    /// Sample requests sent.
    pub sent: u64,
    /// Answered 200.
    pub ok: u64,
    /// Answered otherwise, or not at all.
    pub failed: u64,
    /// Of the failed, answered by nobody (transport errors; resolved by reading
    /// the stream).
    pub transport_errors: u64,
    /// `sent / elapsed_s`.
    pub per_s: f64,
    /// Paced runs: requests sent more than 10 ms after their scheduled time
    /// (the harness or the daemon could not keep up).
    pub late: u64,
}

/// The correctness verdict.
#[derive(Debug, Clone, Serialize)]
pub struct Correctness {
    /// All checks passed.
    pub passed: bool,
    /// Streams checked.
    pub streams_checked: usize,
    /// Streams with at least one failure.
    pub streams_failed: usize,
    /// Largest daemon-vs-closed-form error, rad (synthetic motions).
    pub max_truth_error_rad: Option<f64>,
    /// The stream it was on.
    pub max_truth_error_stream: Option<String>,
    /// The tolerance on that stream, rad.
    pub max_truth_error_tolerance_rad: Option<f64>,
    /// Largest daemon-vs-reference-integration error, rad.
    pub max_reference_error_rad: f64,
    /// The reference tolerance, rad.
    pub reference_tolerance_rad: f64,
    /// Run-level failures (e.g. `/metrics` disagreeing with the harness).
    pub run_failures: Vec<String>,
    /// Per-stream verdicts: failed streams first, then up to 20 others.
    pub streams: Vec<StreamCheck>,
}

/// Everything a run measured.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// `orient-load` version.
    pub version: String,
    /// The run as configured.
    pub config: RunConfig,
    /// Wall time from the first send to the last answer, s.
    pub elapsed_s: f64,
    /// Samples.
    pub samples: SampleFigures,
    /// Requests.
    pub requests: RequestFigures,
    /// Rejected samples by `"<status> <reason>"` or `"transport <kind>"`.
    pub rejected_by_reason: BTreeMap<String, u64>,
    /// Request latency (sent → answer read), µs.
    pub latency_us: Summary,
    /// Paced runs: latency from the scheduled send time, µs (corrected for
    /// coordinated omission).
    pub latency_from_schedule_us: Option<Summary>,
    /// Sample sent → visible in `GET attitude`, µs (an upper bound: includes up
    /// to one poll interval and the poll's own round trip).
    pub freshness_us: Summary,
    /// Freshness reader polls that failed.
    pub reader_errors: u64,
    /// Latency per 0.5 s window.
    pub timeline: Vec<Window>,
    /// Daemon-side figures from `/metrics` (`null` if it could not be read).
    pub daemon: Option<DaemonFigures>,
    /// Harness CPU use and machine load.
    pub cpu: CpuReport,
    /// The verdict.
    pub correctness: Correctness,
}

impl Report {
    /// Whether every correctness check passed.
    pub fn passed(&self) -> bool {
        self.correctness.passed
    }

    /// The summary table.
    pub fn table(&self) -> String {
        let mut o = String::new();
        self.table_run(&mut o);
        self.table_counts(&mut o);
        self.table_latencies(&mut o);
        self.table_machine(&mut o);
        self.table_correctness(&mut o);
        o
    }

    /// The run: what was sent how, for how long.
    fn table_run(&self, o: &mut String) {
        let c = &self.config;
        let _ = writeln!(
            o,
            "orient-load {}: {} streams x {} Hz, batch {}, motion {}, {} {} over {} connection(s)",
            self.version,
            c.streams,
            c.rate_hz,
            c.batch,
            c.motion,
            c.transport,
            c.encoding,
            c.connections
        );
        let _ = writeln!(
            o,
            "  target {}   elapsed {:.2} s   integrator {} (daemon: {})",
            c.target_samples_per_s
                .map_or("max".to_string(), |t| format!("{t:.0} samples/s")),
            self.elapsed_s,
            c.integrator,
            c.daemon_integrator
        );
    }

    /// Samples and requests, totals and rates, rejections by reason.
    fn table_counts(&self, o: &mut String) {
        let s = &self.samples;
        let r = &self.requests;
        let _ = writeln!(o);
        let _ = writeln!(o, "  {:<26}{:>14}{:>14}", "", "total", "per second");
        let _ = writeln!(
            o,
            "  {:<26}{:>14}{:>14.0}",
            "samples offered", s.sent, s.offered_per_s
        );
        let _ = writeln!(
            o,
            "  {:<26}{:>14}{:>14.0}",
            "samples accepted", s.accepted, s.accepted_per_s
        );
        let _ = writeln!(
            o,
            "  {:<26}{:>14}   ({} deliberately invalid)",
            "samples rejected", s.rejected, s.rejected_expected
        );
        let _ = writeln!(o, "  {:<26}{:>14}{:>14.0}", "requests", r.sent, r.per_s);
        let _ = writeln!(
            o,
            "  {:<26}{:>14}   ({} transport errors, {} sent late)",
            "requests failed", r.failed, r.transport_errors, r.late
        );
        for (k, v) in &self.rejected_by_reason {
            let _ = writeln!(o, "    rejected {k:<20}{v:>12}");
        }
    }

    /// Request latency and freshness percentiles.
    fn table_latencies(&self, o: &mut String) {
        let _ = writeln!(o);
        let _ = writeln!(
            o,
            "  {:<26}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>10}",
            "µs", "count", "p50", "p90", "p99", "p99.9", "max", "mean"
        );
        let mut row = |name: &str, h: &Summary| {
            let _ = writeln!(
                o,
                "  {:<26}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>10.0}",
                name, h.count, h.p50, h.p90, h.p99, h.p999, h.max, h.mean
            );
        };
        row("request latency", &self.latency_us);
        if let Some(h) = &self.latency_from_schedule_us {
            row("latency from schedule", h);
        }
        row("freshness (sent->visible)", &self.freshness_us);
        let _ = writeln!(o);
    }

    /// The daemon's own counters and the harness's CPU.
    fn table_machine(&self, o: &mut String) {
        if let Some(d) = &self.daemon {
            let _ = writeln!(
                o,
                "  daemon /metrics: accepted {:.0}, rejected {:.0}, batches {:.0}, mean handling {:.0} µs, streams {:.0}",
                d.samples_accepted,
                d.samples_rejected_by_reason.values().sum::<f64>() + 0.0,
                d.batches_accepted,
                d.batch_latency_mean_us,
                d.streams
            );
        } else {
            let _ = writeln!(o, "  daemon /metrics: unavailable");
        }
        let cpu = &self.cpu;
        let _ = writeln!(
            o,
            "  harness CPU: {:.2} s user + {:.2} s system = {:.2} cores; machine busy {:.0} % of {} CPUs",
            cpu.harness_user_s,
            cpu.harness_system_s,
            cpu.harness_cores,
            cpu.machine_busy_fraction * 100.0,
            cpu.cpus
        );
    }

    /// The correctness verdict and its failures.
    fn table_correctness(&self, o: &mut String) {
        let k = &self.correctness;
        let _ = writeln!(o);
        let _ = writeln!(
            o,
            "  correctness: {} ({} streams checked, {} failed)",
            if k.passed { "PASSED" } else { "FAILED" },
            k.streams_checked,
            k.streams_failed
        );
        if let Some(e) = k.max_truth_error_rad {
            let _ = writeln!(
                o,
                "    max error vs closed form  {:.3e} rad on {} (tolerance {:.3e})",
                e,
                k.max_truth_error_stream.as_deref().unwrap_or("?"),
                k.max_truth_error_tolerance_rad.unwrap_or(f64::NAN)
            );
        }
        let _ = writeln!(
            o,
            "    max error vs reference    {:.3e} rad (tolerance {:e})",
            k.max_reference_error_rad, k.reference_tolerance_rad
        );
        for f in &k.run_failures {
            let _ = writeln!(o, "    FAIL: {f}");
        }
        for s in k.streams.iter().filter(|s| !s.failures.is_empty()).take(10) {
            for f in &s.failures {
                let _ = writeln!(o, "    FAIL {}: {f}", s.stream);
            }
        }
    }
}
