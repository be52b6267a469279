//! Prometheus metrics (prometheus-client, one registry per daemon instance so
//! that tests can run many daemons in one process).

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;
use std::sync::{Arc, OnceLock};

/// Labels of the rejection counter.
#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct RejectLabels {
    /// `http` or `shm`.
    pub transport: String,
    /// Why (see `RejectReason::as_str`, plus `malformed`, `unknown_stream`, ...).
    pub reason: String,
}

/// Labels by transport.
#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct TransportLabels {
    /// `http` or `shm`.
    pub transport: String,
}

/// Labels of the HTTP response counter.
#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct StatusLabels {
    /// HTTP status code.
    pub status: String,
}

/// Every metric the daemon exports.
pub struct Metrics {
    registry: Registry,
    /// Samples accepted, by transport.
    pub accepted: Family<TransportLabels, Counter>,
    /// Samples rejected, by transport and reason (a whole rejected batch counts).
    pub rejected: Family<RejectLabels, Counter>,
    /// Accepted batches, by transport.
    pub batches: Family<TransportLabels, Counter>,
    /// Time to handle one HTTP sample POST, from the body read to the answer, s.
    pub batch_latency: Histogram,
    /// Streams currently held.
    pub streams: Gauge,
    /// Connected WebSocket clients.
    pub ws_clients: Gauge,
    /// Bytes of history the streams' rings are charged for (`--max-history-mb`).
    pub history_bytes: Gauge,
    /// The history budget, bytes.
    pub history_budget_bytes: Gauge,
    /// Duration of one snapshot write (all dirty streams), s.
    pub snapshot_duration: Histogram,
    /// Streams written by snapshots.
    pub snapshot_streams: Counter,
    /// Duration of one group commit in sync mode, s.
    pub commit_duration: Histogram,
    /// Persistence failures.
    pub persist_errors: Counter,
    /// HTTP responses by status.
    pub responses: Family<StatusLabels, Counter>,
    /// The recorder's counters (`--record`).
    pub record: crate::record::RecordStats,
    accepted_http: Counter,
    batches_http: Counter,
    /// Where the shared-memory totals come from, once the adapter runs.
    shm: Arc<OnceLock<orient_shm::StatsReader>>,
}

/// Exports the shared-memory adapter's own totals at scrape time.
#[derive(Debug)]
struct ShmCollector(Arc<OnceLock<orient_shm::StatsReader>>);

impl prometheus_client::collector::Collector for ShmCollector {
    fn encode(
        &self,
        mut encoder: prometheus_client::encoding::DescriptorEncoder,
    ) -> Result<(), std::fmt::Error> {
        use prometheus_client::encoding::EncodeMetric;
        use prometheus_client::metrics::counter::ConstCounter;
        use prometheus_client::metrics::gauge::ConstGauge;
        let Some(reader) = self.0.get() else {
            return Ok(());
        };
        let s = reader.stats();
        let mut counter = |name: &str, help: &str, v: u64| -> Result<(), std::fmt::Error> {
            let c = ConstCounter::new(v);
            c.encode(encoder.encode_descriptor(name, help, None, c.metric_type())?)
        };
        counter(
            "shm_attitudes_published",
            "Attitudes published on streams' own shared-memory services",
            s.attitudes_published,
        )?;
        counter(
            "shm_attitudes_multiplexed",
            "Attitudes published on the all-streams shared-memory service",
            s.attitudes_multiplexed,
        )?;
        counter(
            "shm_attitudes_coalesced",
            "Updates folded into a later one because the shared-memory outbox was full",
            s.attitudes_coalesced,
        )?;
        counter(
            "shm_attitudes_refused",
            "Updates without a per-stream service because the limit of such services was reached",
            s.attitude_refused,
        )?;
        counter(
            "shm_attitude_errors",
            "Failures to open a shared-memory attitude service or to publish on one",
            s.attitude_errors,
        )?;
        counter(
            "shm_results_published",
            "Ingest results published on shared memory",
            s.results_published,
        )?;
        counter(
            "shm_dead_nodes_cleaned",
            "Dead iceoryx2 nodes removed",
            s.dead_nodes_cleaned,
        )?;
        counter(
            "shm_receive_errors",
            "Errors receiving from the shared-memory gyro service",
            s.receive_errors,
        )?;
        for (name, help, v) in [
            (
                "shm_stream_services",
                "Streams with a shared-memory attitude service of their own",
                s.attitude_services,
            ),
            (
                "shm_stream_services_limit",
                "Most streams with a shared-memory attitude service of their own",
                s.attitude_services_limit,
            ),
        ] {
            let g = ConstGauge::new(i64::try_from(v).unwrap_or(i64::MAX));
            g.encode(encoder.encode_descriptor(name, help, None, g.metric_type())?)?;
        }
        Ok(())
    }
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// A fresh registry with every metric registered.
    #[must_use]
    pub fn new() -> Self {
        let mut registry = Registry::with_prefix("orientd");
        let accepted = Family::<TransportLabels, Counter>::default();
        let rejected = Family::<RejectLabels, Counter>::default();
        let batches = Family::<TransportLabels, Counter>::default();
        // 10 µs … ~5 s.
        let batch_latency = Histogram::new(exponential_buckets(1e-5, 2.0, 20));
        let streams = Gauge::default();
        let ws_clients = Gauge::default();
        let history_bytes = Gauge::default();
        let history_budget_bytes = Gauge::default();
        let snapshot_duration = Histogram::new(exponential_buckets(1e-4, 2.0, 18));
        let snapshot_streams = Counter::default();
        let commit_duration = Histogram::new(exponential_buckets(1e-4, 2.0, 18));
        let persist_errors = Counter::default();
        let responses = Family::<StatusLabels, Counter>::default();
        registry.register("samples_accepted", "Samples accepted", accepted.clone());
        registry.register(
            "samples_rejected",
            "Samples rejected, by reason",
            rejected.clone(),
        );
        registry.register("batches_accepted", "Batches accepted", batches.clone());
        registry.register(
            "batch_latency_seconds",
            "Time to handle one HTTP sample batch",
            batch_latency.clone(),
        );
        registry.register("streams", "Streams held", streams.clone());
        registry.register(
            "ws_clients",
            "Connected WebSocket clients",
            ws_clients.clone(),
        );
        registry.register(
            "history_bytes",
            "Bytes of kept history (allocated ring capacity, 64 B an entry)",
            history_bytes.clone(),
        );
        registry.register(
            "history_budget_bytes",
            "The global budget for kept history (--max-history-mb)",
            history_budget_bytes.clone(),
        );
        registry.register(
            "snapshot_duration_seconds",
            "Duration of one snapshot write",
            snapshot_duration.clone(),
        );
        registry.register(
            "snapshot_streams_written",
            "Streams written by snapshots",
            snapshot_streams.clone(),
        );
        registry.register(
            "commit_duration_seconds",
            "Duration of one sync-mode group commit",
            commit_duration.clone(),
        );
        registry.register(
            "persist_errors",
            "Failed writes of state (disk full, read-only, I/O error)",
            persist_errors.clone(),
        );
        registry.register(
            "http_responses",
            "HTTP responses by status",
            responses.clone(),
        );
        let record = crate::record::RecordStats::default();
        for (name, help, c) in [
            (
                "record_messages",
                "Messages written to recording files",
                &record.messages,
            ),
            (
                "record_dropped",
                "Batches not recorded because the recording writer was behind",
                &record.dropped,
            ),
            (
                "record_bytes",
                "Bytes written to recording files",
                &record.bytes,
            ),
            ("record_files", "Recording files begun", &record.files),
            (
                "record_errors",
                "Recording write failures (each begins a new file)",
                &record.errors,
            ),
        ] {
            registry.register(name, help, c.clone());
        }
        let http = TransportLabels {
            transport: "http".into(),
        };
        let accepted_http = accepted.get_or_create(&http).clone();
        let batches_http = batches.get_or_create(&http).clone();
        let shm = Arc::new(OnceLock::new());
        registry.register_collector(Box::new(ShmCollector(shm.clone())));
        Self {
            registry,
            accepted,
            rejected,
            batches,
            batch_latency,
            streams,
            ws_clients,
            history_bytes,
            history_budget_bytes,
            snapshot_duration,
            snapshot_streams,
            commit_duration,
            persist_errors,
            responses,
            record,
            accepted_http,
            batches_http,
            shm,
        }
    }

    /// Exports the shared-memory adapter's totals from now on.
    pub fn set_shm(&self, reader: orient_shm::StatsReader) {
        let _ = self.shm.set(reader);
    }

    /// Counts an accepted HTTP batch of `n` samples.
    pub fn http_accepted(&self, n: u64) {
        self.accepted_http.inc_by(n);
        self.batches_http.inc();
    }

    /// Counts a rejected batch of `n` samples.
    pub fn rejected(&self, transport: &str, reason: &str, n: u64) {
        self.rejected
            .get_or_create(&RejectLabels {
                transport: transport.into(),
                reason: reason.into(),
            })
            .inc_by(n.max(1));
    }

    /// The OpenMetrics text exposition (which Prometheus reads).
    #[must_use]
    pub fn render(&self) -> String {
        let mut out = String::new();
        if prometheus_client::encoding::text::encode(&mut out, &self.registry).is_err() {
            out.clear();
        }
        out
    }
}
