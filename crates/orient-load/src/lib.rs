//! orient-load: a load-test harness that treats orientd as a black box.
//!
//! Key design decision: the harness knows the daemon only through its wire types
//! (`orient-wire`) and its documented HTTP API, so what it measures and verifies
//! is what any client would see. The one piece of the daemon's code it uses is
//! orient-core's integrator, as an *offline reference* for replayed recordings
//! (checking transport and bookkeeping); closed-form motions are checked against
//! truth computed without orient-core (checking the math). See [`verify`].
//!
//! Shape of a run ([`run`]): check the daemon is reachable and the token is
//! accepted, scrape `/metrics`, create N streams, then K sender tasks (each with
//! its own keep-alive connection and one request in flight) send B-sample batches
//! on schedule, while freshness readers poll `GET attitude` of a few streams; at
//! the end every stream's attitude and counters are read and compared with the
//! harness's ledger, `/metrics` is scraped again, and a [`Report`] is built.
//!
//! Transports: sample batches go through [`transport::Transport`]: HTTP, or
//! shared memory (`--transport shm`, [`shm`]), where batches are published on
//! the daemon's iceoryx2 gyro service, outcomes come from its results service,
//! and freshness is measured by one subscriber of the daemon's all-streams
//! attitude service instead of GET polls.
//! Control requests (create, read, metrics) are always HTTP.

pub mod cdr;
pub mod config;
pub mod motion;
pub mod plot;
pub mod replay;
pub mod report;
pub mod scrape;
pub mod shm;
pub mod stats;
pub mod transport;
pub mod verify;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use orient_wire::Sample;
use orient_wire::json::{GyroFrame, Integrator, StreamConfigRequest};
use thiserror::Error;
use tokio::task::JoinSet;

pub use config::{Args, Config, ConfigError};
pub use report::Report;
pub use verify::WRONG_TRUTH_RAD;

use crate::config::Pace;
use crate::motion::{Motion, StreamMotion};
use crate::stats::{CpuReport, CpuSample, Summary, TaskStats};
use crate::transport::{BatchOutcome, Control, HttpFailure, Transport};
use crate::verify::{Ledger, Observed, StreamCheck};

/// Why a run could not be carried out (a run that completes but finds wrong
/// attitudes is not an error: it is a [`Report`] whose `passed()` is false).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LoadError {
    /// Bad arguments or replay file (exit 2).
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// No answer from the daemon (exit 3).
    #[error("cannot reach the daemon at {url}: {detail}")]
    Unreachable {
        /// Base URL.
        url: String,
        /// The transport error.
        detail: String,
    },
    /// 401 or 403 (exit 4).
    #[error("{what}: {status} {} — {detail}", if *status == 401 { "unauthenticated (missing or unknown token: pass --token)" } else { "forbidden (the token lacks the scope)" })]
    Auth {
        /// What was attempted, with the scope it needs.
        what: String,
        /// 401 or 403.
        status: u16,
        /// The problem detail.
        detail: String,
    },
    /// `PUT /v1/streams/{id}` refused (exit 5).
    #[error("cannot create stream {id:?}: {status} {detail}")]
    CreateStream {
        /// The stream id.
        id: String,
        /// HTTP status.
        status: u16,
        /// The problem detail.
        detail: String,
    },
    /// The report or plot could not be written (exit 6).
    #[error("cannot write {path}: {detail}")]
    Output {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        detail: String,
    },
    /// Any other failure talking to the daemon (exit 7).
    #[error("{what}: {detail}")]
    Daemon {
        /// What was attempted.
        what: String,
        /// What went wrong.
        detail: String,
    },
}

impl LoadError {
    /// The process exit code for this error (see `--help`).
    pub fn exit_code(&self) -> u8 {
        match self {
            LoadError::Config(_) => 2,
            LoadError::Unreachable { .. } => 3,
            LoadError::Auth { .. } => 4,
            LoadError::CreateStream { .. } => 5,
            LoadError::Output { .. } => 6,
            LoadError::Daemon { .. } => 7,
        }
    }
}

/// Exit code of a completed run: 0 passed, 1 correctness failure.
pub fn exit_code(report: &Report) -> u8 {
    if report.passed() { 0 } else { 1 }
}

/// Maps a control-request failure: no answer → unreachable, 401/403 → auth.
fn control_error(config: &Config, what: &str, f: HttpFailure) -> LoadError {
    match f.status {
        0 => LoadError::Unreachable {
            url: config.url.clone(),
            detail: f.detail,
        },
        401 | 403 => LoadError::Auth {
            what: what.to_string(),
            status: f.status,
            detail: f.detail,
        },
        s => LoadError::Daemon {
            what: what.to_string(),
            detail: format!("{s} {}", f.detail),
        },
    }
}

/// A freshness probe: the stream's `samples` once the batch is applied, and
/// when the batch was sent.
struct Pending {
    cum: u64,
    sent: Instant,
}

/// State shared by all tasks (counters for the progress bar, stop flags,
/// freshness queues).
#[derive(Default)]
struct Shared {
    sent: AtomicU64,
    accepted: AtomicU64,
    rejected: AtomicU64,
    requests: AtomicU64,
    /// Senders must stop (a fatal error elsewhere).
    abort: AtomicBool,
    /// Readers may stop.
    readers_stop: AtomicBool,
    /// Per stream index: the freshness queue of a watched stream.
    watch: Vec<Option<Mutex<VecDeque<Pending>>>>,
}

/// One stream as a sender task holds it.
struct Slot {
    index: usize,
    ledger: Ledger,
    next_k: u64,
    batch_no: u64,
    max_rate: f64,
    done: bool,
}

/// What a sender task reports back.
#[derive(Default)]
struct SenderOut {
    slots: Vec<(usize, Ledger)>,
    stats: TaskStats,
    requests: u64,
    ok: u64,
    failed: u64,
    transport_errors: u64,
    late: u64,
    rejected_expected: u64,
}

/// Runs the load test described by `config` and returns its report (also written
/// to `--json`/`--plot` when set). Must be called inside a Tokio runtime.
pub async fn run(config: Config) -> Result<Report, LoadError> {
    let config = Arc::new(config);
    let control = Control::new(&config)?;

    control
        .health()
        .await
        .map_err(|f| control_error(&config, "GET /healthz", f))?;
    control
        .list()
        .await
        .map_err(|f| control_error(&config, "GET /v1/streams (needs scope read)", f))?;
    let metrics_before = match control.metrics().await {
        Ok(t) => Some(scrape::parse(&t)),
        Err(f) if f.status == 401 || f.status == 403 => {
            return Err(control_error(&config, "GET /metrics (needs scope read)", f));
        }
        Err(_) => None,
    };

    let shm_on = config.transport == config::TransportKind::Shm;
    let (ledgers, keys) = create_streams(&config, &control).await?;
    let shm_client = if shm_on {
        let map = ledgers
            .iter()
            .zip(&keys)
            .map(|((_, l), &k)| (l.id.clone(), k))
            .collect();
        let s = config.shm.clone();
        let (batch, timeout) = (config.batch, config.timeout);
        let c = tokio::task::spawn_blocking(move || shm::ShmClient::start(&s, map, batch, timeout))
            .await
            .map_err(|e| LoadError::Daemon {
                what: "starting the shm client".into(),
                detail: e.to_string(),
            })?
            .map_err(|detail| LoadError::Daemon {
                what: "shared memory".into(),
                detail,
            })?;
        Some(Arc::new(c))
    } else {
        None
    };

    // Freshness: watch `freshness_streams` streams spread over the fleet.
    let n = config.streams;
    let f = config.freshness_streams;
    let watched: Vec<usize> = (0..f).map(|j| j * n / f).collect();
    let shared = Arc::new(Shared {
        watch: (0..n)
            .map(|i| watched.contains(&i).then(|| Mutex::new(VecDeque::new())))
            .collect(),
        ..Shared::default()
    });

    let cpu0 = CpuSample::now();
    let start = Instant::now();

    let mut readers = JoinSet::new();
    if shm_on {
        if !watched.is_empty() {
            // One subscription to the all-streams attitude service (it exists
            // from daemon start), filtered by the watched streams' keys.
            let w: Vec<shm::Watched> = watched
                .iter()
                .map(|&index| shm::Watched {
                    index,
                    shm_key: keys[index],
                })
                .collect();
            let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
            let (s, sh) = (config.shm.clone(), shared.clone());
            readers.spawn_blocking(move || shm_reader(s, w, sh, ready_tx));
            // Subscribed before the first batch, so no update is missed.
            let _ = ready_rx.await;
        }
    } else {
        for &i in &watched {
            let c = Control::dedicated(&config)?;
            let id = ledgers[i].1.id.clone();
            readers.spawn(reader(i, id, c, shared.clone(), config.poll_interval));
        }
    }
    let progress = progress_task(&config, shared.clone(), start);

    // Partition the streams among K senders: stream i goes to sender i mod K.
    let k = config.connections;
    let mut groups: Vec<Vec<Slot>> = (0..k).map(|_| Vec::new()).collect();
    for (i, (max_rate, ledger)) in ledgers.into_iter().enumerate() {
        groups[i % k].push(Slot {
            index: i,
            ledger,
            next_k: 0,
            batch_no: 0,
            max_rate,
            done: false,
        });
    }
    let mut senders = JoinSet::new();
    for slots in groups {
        let t = Transport::new(&config, shm_client.as_ref())?;
        senders.spawn(sender(
            slots,
            t,
            control.clone(),
            config.clone(),
            shared.clone(),
            start,
        ));
    }
    let mut outs = Vec::new();
    let mut fatal = None;
    while let Some(r) = senders.join_next().await {
        match r {
            Ok(Ok(o)) => outs.push(o),
            Ok(Err(e)) => {
                shared.abort.store(true, Ordering::Relaxed);
                fatal.get_or_insert(e);
            }
            Err(e) => {
                shared.abort.store(true, Ordering::Relaxed);
                fatal.get_or_insert(LoadError::Daemon {
                    what: "a sender task failed".into(),
                    detail: e.to_string(),
                });
            }
        }
    }
    let elapsed = start.elapsed();
    let cpu1 = CpuSample::now();
    if let Some(c) = shm_client {
        // Every sender is done, so nothing is in flight: the thread ends soon.
        let _ = tokio::task::spawn_blocking(move || c.shutdown()).await;
    }

    // Let the readers see the last batches (at most 2 s), then stop them.
    let drain_until = Instant::now() + Duration::from_secs(2);
    while fatal.is_none()
        && Instant::now() < drain_until
        && shared
            .watch
            .iter()
            .flatten()
            .any(|q| !q.lock().map(|q| q.is_empty()).unwrap_or(true))
    {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    shared.readers_stop.store(true, Ordering::Relaxed);
    let mut reader_stats = TaskStats::default();
    let mut reader_errors = 0;
    while let Some(r) = readers.join_next().await {
        if let Ok((s, e)) = r {
            reader_stats.merge(&s);
            reader_errors += e;
        }
    }
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    if let Some(e) = fatal {
        return Err(e);
    }

    // Verify every stream.
    let mut all = TaskStats::default();
    let mut ledgers: Vec<(usize, Ledger)> = Vec::new();
    let (mut requests, mut ok, mut failed, mut transport_errors, mut late, mut rejected_expected) =
        (0, 0, 0, 0, 0, 0);
    for o in outs {
        all.merge(&o.stats);
        requests += o.requests;
        ok += o.ok;
        failed += o.failed;
        transport_errors += o.transport_errors;
        late += o.late;
        rejected_expected += o.rejected_expected;
        ledgers.extend(o.slots);
    }
    ledgers.sort_by_key(|(i, _)| *i);
    let metrics_after = match control.metrics().await {
        Ok(t) => Some(scrape::parse(&t)),
        Err(_) => None,
    };
    let mut checks = Vec::with_capacity(ledgers.len());
    for (_, l) in &ledgers {
        checks.push(check_stream(&config, &control, l).await);
    }
    if !config.keep_streams {
        for (_, l) in &ledgers {
            let _ = control.delete_stream(&l.id).await;
        }
    }

    let sent: u64 = ledgers.iter().map(|(_, l)| l.sent).sum();
    let accepted: u64 = ledgers.iter().map(|(_, l)| l.accepted).sum();
    let rejected: u64 = ledgers.iter().map(|(_, l)| l.rejected).sum();
    let daemon = match (&metrics_before, &metrics_after) {
        (Some(b), Some(a)) => Some(scrape::figures_for(b, a, transport_name(&config))),
        _ => None,
    };
    let mut run_failures = Vec::new();
    if sent != accepted + rejected {
        run_failures.push(format!(
            "bookkeeping: sent {sent} != accepted {accepted} + rejected {rejected}"
        ));
    }
    if let Some(d) = &daemon
        && d.samples_accepted < accepted as f64
    {
        // Other clients can only add to the daemon's count, never subtract.
        run_failures.push(format!(
            "/metrics counted {} accepted samples during the run, fewer than the {accepted} acknowledged",
            d.samples_accepted
        ));
    }
    let secs = elapsed.as_secs_f64().max(1e-9);
    let correctness = summarise(checks, run_failures);
    let report = Report {
        version: env!("CARGO_PKG_VERSION").to_string(),
        config: run_config(&config),
        elapsed_s: elapsed.as_secs_f64(),
        samples: report::SampleFigures {
            sent,
            accepted,
            rejected,
            rejected_expected,
            offered_per_s: sent as f64 / secs,
            accepted_per_s: accepted as f64 / secs,
            target_per_s: target(&config),
        },
        requests: report::RequestFigures {
            sent: requests,
            ok,
            failed,
            transport_errors,
            per_s: requests as f64 / secs,
            late,
        },
        rejected_by_reason: all.rejected_by_reason.clone(),
        latency_us: Summary::of(&all.latency),
        latency_from_schedule_us: target(&config).map(|_| Summary::of(&all.latency_from_schedule)),
        freshness_us: Summary::of(&reader_stats.freshness),
        reader_errors,
        timeline: stats::timeline(&all.windows),
        daemon,
        cpu: CpuReport::between(&cpu0, &cpu1, elapsed),
        correctness,
    };
    if let Some(path) = &config.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| LoadError::Output {
            path: path.clone(),
            detail: e.to_string(),
        })?;
        std::fs::write(path, text + "\n").map_err(|e| LoadError::Output {
            path: path.clone(),
            detail: e.to_string(),
        })?;
    }
    if let Some(path) = &config.plot {
        let title = format!(
            "orient-load: {} streams x {} Hz, batch {}, {} {}",
            config.streams,
            config.rate_hz,
            config.batch,
            report.config.transport,
            report.config.encoding
        );
        plot::write(path, &title, &report.timeline).map_err(|detail| LoadError::Output {
            path: path.clone(),
            detail,
        })?;
    }
    Ok(report)
}

fn target(config: &Config) -> Option<f64> {
    match config.pace {
        Pace::Target(t) => Some(t),
        Pace::Max => None,
    }
}

fn transport_name(c: &Config) -> &'static str {
    match c.transport {
        config::TransportKind::Http => "http",
        config::TransportKind::Shm => "shm",
    }
}

fn integrator_name(i: Integrator) -> String {
    match i {
        Integrator::Euler => "euler",
        Integrator::Exp => "exp",
        Integrator::Coning => "coning",
    }
    .to_string()
}

fn run_config(c: &Config) -> report::RunConfig {
    report::RunConfig {
        url: c.url.clone(),
        transport: transport_name(c).into(),
        encoding: match c.encoding {
            config::Encoding::Json => "json",
            config::Encoding::Protobuf => "protobuf",
        }
        .into(),
        streams: c.streams,
        rate_hz: c.rate_hz,
        batch: c.batch,
        motion: c.motion.name().into(),
        replay: match &c.motion {
            Motion::Replay(r) => Some(r.path.clone()),
            _ => None,
        },
        target_samples_per_s: target(c),
        duration_s: c.stop.duration.map(|d| d.as_secs_f64()),
        samples_per_stream: c.stop.samples,
        connections: c.connections,
        freshness_streams: c.freshness_streams,
        integrator: integrator_name(c.integrator),
        daemon_integrator: integrator_name(c.daemon_integrator),
        jitter: c.jitter,
        inject_invalid_every: c.inject_invalid_every,
        inject_wrong_truth: c.inject_wrong_truth,
    }
}

/// The largest rate a stream may see, for its `max_rate`: the daemon's default
/// (100 rad/s) unless the motion needs more.
fn needed_max_rate(motion: &Motion) -> Option<f64> {
    let peak = match motion {
        Motion::Replay(r) => r
            .samples
            .iter()
            .map(|(_, g)| (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt())
            .fold(0.0, f64::max),
        m => m.max_rate().unwrap_or(0.0),
    };
    (peak * 1.5 > 100.0).then_some(peak * 1.5)
}

/// Creates the fleet: each stream's `max_rate` and ledger, and its `shm_key`.
async fn create_streams(
    config: &Config,
    control: &Control,
) -> Result<(Vec<(f64, Ledger)>, Vec<u64>), LoadError> {
    let max_rate = needed_max_rate(&config.motion);
    let mut out = Vec::with_capacity(config.streams);
    let mut keys = Vec::with_capacity(config.streams);
    for i in 0..config.streams {
        let id = format!("{}{i}", config.stream_prefix);
        let motion = StreamMotion::new(
            &config.motion,
            i,
            config.streams,
            config.rate_hz,
            config.jitter,
            config.seed,
        );
        let req = StreamConfigRequest {
            initial_attitude: Some(motion.initial_attitude()),
            gyro_frame: Some(GyroFrame::Body),
            integrator: Some(config.daemon_integrator),
            max_rate,
            max_gap_s: Some(config.max_gap_s),
            ..StreamConfigRequest::default()
        };
        let (desc, created) = control
            .put_stream(&id, &req)
            .await
            .map_err(|f| match f.status {
                0 | 401 | 403 => {
                    control_error(config, "PUT /v1/streams/{id} (needs scope admin)", f)
                }
                s => LoadError::CreateStream {
                    id: id.clone(),
                    status: s,
                    detail: f.detail,
                },
            })?;
        let mr = desc.config.max_rate;
        keys.push(desc.shm_key);
        out.push((mr, Ledger::new(&desc, created, motion, config.integrator)));
    }
    Ok((out, keys))
}

/// A deliberately invalid copy of `batch`, and the status it must get: a repeated
/// `t_ns` (409) or a rate above `max_rate` (422), alternating.
fn invalid_copy(
    batch: &[Sample],
    last_t: Option<u64>,
    max_rate: f64,
    n: u64,
) -> (Vec<Sample>, u16) {
    let mut bad = batch.to_vec();
    if n.is_multiple_of(2) {
        if bad.len() >= 2 {
            bad[1].0 = bad[0].0;
            return (bad, 409);
        }
        if let Some(t) = last_t {
            bad[0].0 = t;
            return (bad, 409);
        }
    }
    let mid = bad.len() / 2;
    bad[mid].1 = [2.0 * max_rate + 1.0, 0.0, 0.0];
    (bad, 422)
}

async fn sender(
    mut slots: Vec<Slot>,
    transport: Transport,
    control: Control,
    cfg: Arc<Config>,
    shared: Arc<Shared>,
    start: Instant,
) -> Result<SenderOut, LoadError> {
    let mut out = SenderOut::default();
    let deadline = cfg.stop.duration.map(|d| start + d);
    let period = match cfg.pace {
        Pace::Target(s) => Some(Duration::from_secs_f64(
            cfg.batch as f64 * cfg.streams as f64 / s,
        )),
        Pace::Max => None,
    };
    let n_streams = cfg.streams as f64;
    let mut round = 0u64;
    'rounds: loop {
        let mut any = false;
        for slot in slots.iter_mut().filter(|s| !s.done) {
            if shared.abort.load(Ordering::Relaxed) {
                break 'rounds;
            }
            let due =
                period.map(|p| start + p.mul_f64(round as f64 + slot.index as f64 / n_streams));
            if let Some(due) = due {
                if deadline.is_some_and(|d| due >= d) {
                    slot.done = true;
                    continue;
                }
                tokio::time::sleep_until(due.into()).await;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                slot.done = true;
                continue;
            }
            let mut len = cfg.batch as u64;
            if let Some(limit) = cfg.stop.samples {
                len = len.min(limit - slot.next_k);
            }
            let batch: Vec<Sample> = (slot.next_k..slot.next_k + len)
                .map(|k| slot.ledger.motion.sample(k))
                .collect();
            slot.batch_no += 1;
            if cfg.inject_invalid_every > 0
                && slot.batch_no.is_multiple_of(cfg.inject_invalid_every)
            {
                let (bad, expect) = invalid_copy(
                    &batch,
                    slot.ledger.last_t_ns,
                    slot.max_rate,
                    slot.batch_no / cfg.inject_invalid_every,
                );
                let o = send_one(
                    &transport, &control, slot, &bad, None, start, &shared, &mut out, false,
                )
                .await?;
                match o {
                    Applied::No(status) => {
                        out.rejected_expected += bad.len() as u64;
                        if status != expect {
                            slot.ledger.failures.push(format!(
                                "deliberately invalid batch got {status}, expected {expect}"
                            ));
                        }
                    }
                    Applied::Yes => slot.ledger.failures.push(format!(
                        "deliberately invalid batch (expected {expect}) was accepted"
                    )),
                }
            }
            send_one(
                &transport, &control, slot, &batch, due, start, &shared, &mut out, true,
            )
            .await?;
            slot.next_k += len;
            if cfg.stop.samples.is_some_and(|l| slot.next_k >= l) {
                slot.done = true;
            }
            any = true;
        }
        if !any {
            break;
        }
        round += 1;
    }
    out.slots = slots.into_iter().map(|s| (s.index, s.ledger)).collect();
    Ok(out)
}

/// Whether a batch ended up applied (`No` carries the status, 0 for no answer).
enum Applied {
    Yes,
    No(u16),
}

/// Sends one batch, books its outcome in the slot's ledger and the stats.
/// `valid`: a real batch (an unexpected rejection is a failure, and freshness
/// is probed) rather than a deliberately invalid one.
#[allow(clippy::too_many_arguments)]
async fn send_one(
    transport: &Transport,
    control: &Control,
    slot: &mut Slot,
    batch: &[Sample],
    due: Option<Instant>,
    start: Instant,
    shared: &Shared,
    out: &mut SenderOut,
    valid: bool,
) -> Result<Applied, LoadError> {
    let n = batch.len() as u64;
    let before = slot.ledger.accepted;
    let watch = if valid {
        shared.watch[slot.index].as_ref()
    } else {
        None
    };
    let sent_at = Instant::now();
    if let Some(due) = due
        && sent_at.saturating_duration_since(due) > Duration::from_millis(10)
    {
        out.late += 1;
    }
    if let Some(q) = watch
        && let Ok(mut q) = q.lock()
    {
        q.push_back(Pending {
            cum: before + n,
            sent: sent_at,
        });
    }
    let outcome = transport.send_batch(&slot.ledger.id, batch).await;
    let done = Instant::now();
    out.requests += 1;
    out.stats.request(sent_at - start, done - sent_at);
    if let Some(due) = due {
        stats::record(
            &mut out.stats.latency_from_schedule,
            done.saturating_duration_since(due),
        );
    }
    slot.ledger.sent += n;
    shared.sent.fetch_add(n, Ordering::Relaxed);
    shared.requests.fetch_add(1, Ordering::Relaxed);
    let applied = match outcome {
        BatchOutcome::Accepted(resp) => {
            out.ok += 1;
            if resp.accepted != n {
                slot.ledger.failures.push(format!(
                    "a batch of {n} was acknowledged with accepted = {}",
                    resp.accepted
                ));
            }
            if resp.t_ns != batch.last().map(|s| s.0) {
                slot.ledger.failures.push(format!(
                    "acknowledged t_ns {:?}, the batch ends at {:?}",
                    resp.t_ns,
                    batch.last().map(|s| s.0)
                ));
            }
            Applied::Yes
        }
        BatchOutcome::Rejected { status, detail } => {
            out.failed += 1;
            if status == 401 || status == 403 {
                return Err(LoadError::Auth {
                    what: format!(
                        "POST /v1/streams/{}/samples (needs scope write)",
                        slot.ledger.id
                    ),
                    status,
                    detail,
                });
            }
            let key = format!("{status} {}", transport::reason(status));
            *out.stats.rejected_by_reason.entry(key).or_default() += n;
            if valid && (400..500).contains(&status) && status != 429 {
                slot.ledger
                    .failures
                    .push(format!("a valid batch was rejected: {status} {detail}"));
            }
            Applied::No(status)
        }
        BatchOutcome::Unknown { error } => {
            out.failed += 1;
            out.transport_errors += 1;
            let kind = error.split(':').next().unwrap_or("error").to_string();
            // Find out by reading the stream (one request in flight per stream,
            // so `samples` tells whether this batch landed).
            let mut seen = None;
            for attempt in 0..5 {
                match control.attitude(&slot.ledger.id).await {
                    Ok(doc) => {
                        seen = Some(doc.samples);
                        break;
                    }
                    Err(_) => tokio::time::sleep(Duration::from_millis(100 << attempt)).await,
                }
            }
            let Some(samples) = seen else {
                return Err(LoadError::Daemon {
                    what: "the daemon stopped answering during the run".into(),
                    detail: error,
                });
            };
            if samples == before + n {
                Applied::Yes
            } else {
                if samples != before {
                    slot.ledger.failures.push(format!(
                        "after a lost answer ({error}) the stream has {samples} samples, neither {before} nor {}",
                        before + n
                    ));
                }
                *out.stats
                    .rejected_by_reason
                    .entry(format!("transport {kind}"))
                    .or_default() += n;
                Applied::No(0)
            }
        }
    };
    match applied {
        Applied::Yes => {
            slot.ledger.accept(batch);
            shared.accepted.fetch_add(n, Ordering::Relaxed);
        }
        Applied::No(_) => {
            slot.ledger.rejected += n;
            shared.rejected.fetch_add(n, Ordering::Relaxed);
            if let Some(q) = watch
                && let Ok(mut q) = q.lock()
            {
                q.pop_back();
            }
        }
    }
    Ok(applied)
}

/// Polls one stream's attitude and records, for each batch that has become
/// visible, the time from its send to the poll's answer.
async fn reader(
    index: usize,
    id: String,
    control: Control,
    shared: Arc<Shared>,
    poll: Duration,
) -> (TaskStats, u64) {
    let mut stats = TaskStats::default();
    let mut errors = 0;
    while !shared.readers_stop.load(Ordering::Relaxed) {
        match control.attitude(&id).await {
            Ok(doc) => {
                let now = Instant::now();
                if let Some(q) = &shared.watch[index]
                    && let Ok(mut q) = q.lock()
                {
                    while let Some(p) = q.front() {
                        if p.cum > doc.samples {
                            break;
                        }
                        stats::record(&mut stats.freshness, now - p.sent);
                        q.pop_front();
                    }
                }
            }
            Err(_) => {
                errors += 1;
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }
        if poll.is_zero() {
            tokio::task::yield_now().await;
        } else {
            tokio::time::sleep(poll).await;
        }
    }
    (stats, errors)
}

/// Freshness over shared memory (a blocking thread, see [`shm::freshness`]):
/// for each batch that has become visible in a received attitude, the time
/// from its publish to the attitude's arrival.
fn shm_reader(
    settings: shm::ShmSettings,
    watched: Vec<shm::Watched>,
    shared: Arc<Shared>,
    ready: tokio::sync::oneshot::Sender<()>,
) -> (TaskStats, u64) {
    let mut stats = TaskStats::default();
    let r = shm::freshness(
        &settings,
        &watched,
        || {
            let _ = ready.send(());
        },
        || shared.readers_stop.load(Ordering::Relaxed),
        |index, samples, now| {
            if let Some(q) = &shared.watch[index]
                && let Ok(mut q) = q.lock()
            {
                while let Some(p) = q.front() {
                    if p.cum > samples {
                        break;
                    }
                    stats::record(&mut stats.freshness, now.saturating_duration_since(p.sent));
                    q.pop_front();
                }
            }
        },
    );
    match r {
        Ok(errors) => (stats, errors),
        Err(e) => {
            eprintln!("orient-load: shm freshness reader: {e}");
            (stats, 1)
        }
    }
}

/// The live progress bar (stderr), when enabled; updated by a background task.
fn progress_task(
    config: &Config,
    shared: Arc<Shared>,
    start: Instant,
) -> Option<indicatif::ProgressBar> {
    use config::ProgressMode;
    use std::io::IsTerminal;
    let on = match config.progress {
        ProgressMode::Always => true,
        ProgressMode::Never => false,
        ProgressMode::Auto => std::io::stderr().is_terminal(),
    };
    if !on {
        return None;
    }
    let by_time = config.stop.duration;
    let total_samples = config.stop.samples.map(|s| s * config.streams as u64);
    let len = match (by_time, total_samples) {
        (Some(d), _) => d.as_millis() as u64,
        (None, Some(s)) => s,
        (None, None) => 1,
    };
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(len),
        indicatif::ProgressDrawTarget::stderr(),
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {percent:>3}% {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let b = bar.clone();
    tokio::spawn(async move {
        let mut last = (Instant::now(), 0u64, 0u64);
        loop {
            tokio::time::sleep(Duration::from_millis(250)).await;
            if b.is_finished() {
                break;
            }
            let now = Instant::now();
            let acc = shared.accepted.load(Ordering::Relaxed);
            let req = shared.requests.load(Ordering::Relaxed);
            let rej = shared.rejected.load(Ordering::Relaxed);
            let dt = (now - last.0).as_secs_f64().max(1e-9);
            b.set_message(format!(
                "{:>9.0} samples/s accepted, {:>7.0} req/s, {acc} accepted, {rej} rejected",
                (acc - last.1) as f64 / dt,
                (req - last.2) as f64 / dt,
            ));
            last = (now, acc, req);
            match by_time {
                Some(_) => b.set_position((now - start).as_millis() as u64),
                None => b.set_position(shared.sent.load(Ordering::Relaxed)),
            }
        }
    });
    Some(bar)
}

async fn check_stream(config: &Config, control: &Control, l: &Ledger) -> StreamCheck {
    let att = control.attitude(&l.id).await;
    let counters = control
        .stream(&l.id)
        .await
        .ok()
        .map(|d| (d.counters.accepted, d.counters.rejected.values().sum()));
    match att {
        Ok(doc) => verify::check(
            l,
            &Observed {
                samples: doc.samples,
                t_ns: doc.t_ns,
                quaternion: doc.quaternion,
                counters,
            },
            config.integrator,
            &config.motion,
            config.tolerance_rad,
            config.inject_wrong_truth,
        ),
        Err(f) => StreamCheck {
            stream: l.id.clone(),
            accepted: l.accepted,
            daemon_samples: 0,
            rejected: l.rejected,
            reference_error_rad: f64::NAN,
            truth_error_rad: None,
            tolerance_rad: None,
            steps: l.steps,
            failures: vec![format!(
                "cannot read the attitude: {} {}",
                f.status, f.detail
            )],
        },
    }
}

fn summarise(checks: Vec<StreamCheck>, run_failures: Vec<String>) -> report::Correctness {
    let failed = checks.iter().filter(|c| !c.failures.is_empty()).count();
    let worst = checks
        .iter()
        .filter_map(|c| c.truth_error_rad.map(|e| (e, c)))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let max_ref = checks
        .iter()
        .map(|c| c.reference_error_rad)
        .fold(
            0.0,
            |a: f64, b| if b.is_nan() { f64::NAN } else { a.max(b) },
        );
    let passed = failed == 0 && run_failures.is_empty() && !checks.is_empty();
    let mut shown: Vec<StreamCheck> = checks
        .iter()
        .filter(|c| !c.failures.is_empty())
        .cloned()
        .collect();
    shown.extend(
        checks
            .iter()
            .filter(|c| c.failures.is_empty())
            .take(20)
            .cloned(),
    );
    report::Correctness {
        passed,
        streams_checked: checks.len(),
        streams_failed: failed,
        max_truth_error_rad: worst.map(|w| w.0),
        max_truth_error_stream: worst.map(|w| w.1.stream.clone()),
        max_truth_error_tolerance_rad: worst.and_then(|w| w.1.tolerance_rad),
        max_reference_error_rad: max_ref,
        reference_tolerance_rad: verify::REFERENCE_TOLERANCE_RAD,
        run_failures,
        streams: shown,
    }
}
