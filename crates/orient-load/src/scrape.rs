//! Daemon-side figures: `/metrics` (Prometheus/OpenMetrics text) scraped before and
//! after the run, reduced to the deltas a reader of the report cares about.

use std::collections::BTreeMap;

use serde::Serialize;

/// One scrape: every sample line as `name{labels}` → value (buckets skipped).
pub type Scrape = BTreeMap<String, f64>;

/// Parses the text exposition; comments and histogram buckets are skipped, and a
/// line that does not parse is ignored (the figures are informative only).
pub fn parse(text: &str) -> Scrape {
    let mut out = Scrape::new();
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        // `name{a="b"} 1.0` or `name 1.0` (an optional timestamp may follow).
        let (key, rest) = match line.find('}') {
            Some(i) => (&line[..=i], line[i + 1..].trim()),
            None => match line.split_once(' ') {
                Some((k, r)) => (k, r.trim()),
                None => continue,
            },
        };
        if key.contains("_bucket") {
            continue;
        }
        if let Some(v) = rest
            .split_whitespace()
            .next()
            .and_then(|v| v.parse::<f64>().ok())
        {
            out.insert(key.to_string(), v);
        }
    }
    out
}

/// What the daemon itself counted during the run (after − before).
#[derive(Debug, Clone, Default, Serialize)]
pub struct DaemonFigures {
    /// `orientd_samples_accepted_total{transport="http"}` delta.
    pub samples_accepted: f64,
    /// `orientd_samples_rejected_total` deltas by `reason` (http transport).
    pub samples_rejected_by_reason: BTreeMap<String, f64>,
    /// `orientd_batches_accepted_total{transport="http"}` delta.
    pub batches_accepted: f64,
    /// Mean server-side handling time of a sample POST over the run, µs
    /// (`orientd_batch_latency_seconds` sum/count deltas).
    pub batch_latency_mean_us: f64,
    /// `orientd_http_responses_total` deltas by status (includes the harness's
    /// own control and reader requests).
    pub http_responses_by_status: BTreeMap<String, f64>,
    /// `orientd_streams` after the run, before the harness deletes its streams.
    pub streams: f64,
    /// Every counter-like series that changed, after − before.
    pub deltas: BTreeMap<String, f64>,
}

fn label<'a>(key: &'a str, name: &str) -> Option<&'a str> {
    let start = key.find(&format!("{name}=\""))? + name.len() + 2;
    let end = key[start..].find('"')? + start;
    Some(&key[start..end])
}

/// Reduces two scrapes to the run's figures (HTTP transport).
pub fn figures(before: &Scrape, after: &Scrape) -> DaemonFigures {
    figures_for(before, after, "http")
}

/// Reduces two scrapes to the run's figures, counting samples and batches of
/// `transport` (`"http"` or `"shm"`; series without the label count for either).
pub fn figures_for(before: &Scrape, after: &Scrape, transport: &str) -> DaemonFigures {
    let delta =
        |k: &str| after.get(k).copied().unwrap_or(0.0) - before.get(k).copied().unwrap_or(0.0);
    let mut f = DaemonFigures::default();
    for (k, v) in after {
        let d = v - before.get(k).copied().unwrap_or(0.0);
        let name = k.split('{').next().unwrap_or(k);
        let http = label(k, "transport").is_none_or(|t| t == transport);
        match name {
            "orientd_samples_accepted_total" if http => f.samples_accepted += d,
            "orientd_batches_accepted_total" if http => f.batches_accepted += d,
            "orientd_samples_rejected_total" if http => {
                let r = label(k, "reason").unwrap_or("?").to_string();
                if d != 0.0 {
                    *f.samples_rejected_by_reason.entry(r).or_default() += d;
                }
            }
            "orientd_http_responses_total" if d != 0.0 => {
                let s = label(k, "status").unwrap_or("?").to_string();
                *f.http_responses_by_status.entry(s).or_default() += d;
            }
            "orientd_streams" => f.streams = *v,
            _ => {}
        }
        if d != 0.0
            && (name.ends_with("_total") || name.ends_with("_sum") || name.ends_with("_count"))
        {
            f.deltas.insert(k.clone(), d);
        }
    }
    let n = delta("orientd_batch_latency_seconds_count");
    if n > 0.0 {
        f.batch_latency_mean_us = delta("orientd_batch_latency_seconds_sum") / n * 1e6;
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    const BEFORE: &str = "# HELP x\n\
        orientd_samples_accepted_total{transport=\"http\"} 10\n\
        orientd_batch_latency_seconds_sum 0.5\n\
        orientd_batch_latency_seconds_count 5\n\
        orientd_batch_latency_seconds_bucket{le=\"0.001\"} 3\n\
        # EOF\n";
    const AFTER: &str = "orientd_samples_accepted_total{transport=\"http\"} 110\n\
        orientd_samples_rejected_total{transport=\"http\",reason=\"out_of_order\"} 4\n\
        orientd_batch_latency_seconds_sum 0.6\n\
        orientd_batch_latency_seconds_count 15\n\
        orientd_http_responses_total{status=\"200\"} 12\n\
        orientd_streams 3\n";

    #[test]
    fn deltas_of_the_interesting_series() {
        let f = figures(&parse(BEFORE), &parse(AFTER));
        assert_eq!(f.samples_accepted, 100.0);
        assert_eq!(f.samples_rejected_by_reason["out_of_order"], 4.0);
        assert!((f.batch_latency_mean_us - 10_000.0).abs() < 1e-6);
        assert_eq!(f.http_responses_by_status["200"], 12.0);
        assert_eq!(f.streams, 3.0);
        assert!(!parse(BEFORE).keys().any(|k| k.contains("bucket")));
    }
}
