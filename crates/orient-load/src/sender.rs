//! The senders: K tasks, each with its own keep-alive connection (or the
//! shared-memory client) and one request in flight, among which the streams
//! are partitioned (stream i to sender i mod K). Each sends its streams'
//! batches in rounds, on schedule (`--pace`) or back to back, books every
//! outcome in the stream's [`Ledger`], and pushes a freshness probe for the
//! watched streams.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use orient_wire::Sample;
use orient_wire::json::IngestResponse;
use tokio::task::JoinSet;

use crate::config::{Config, Pace};
use crate::error::LoadError;
use crate::freshness::Pending;
use crate::run::Shared;
use crate::shm::ShmClient;
use crate::stats::{self, TaskStats};
use crate::transport::{self, BatchOutcome, Control, Transport};
use crate::verify::Ledger;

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
pub(crate) struct SenderOut {
    /// Its streams' ledgers, by stream index.
    pub(crate) slots: Vec<(usize, Ledger)>,
    pub(crate) stats: TaskStats,
    pub(crate) requests: u64,
    pub(crate) ok: u64,
    pub(crate) failed: u64,
    pub(crate) transport_errors: u64,
    pub(crate) late: u64,
    pub(crate) rejected_expected: u64,
}

/// Runs the senders over the fleet (`(max_rate, ledger)` by stream index)
/// until each is done; the first fatal error stops them all and is returned.
pub(crate) async fn run_all(
    fleet: Vec<(f64, Ledger)>,
    config: &Arc<Config>,
    control: &Control,
    shm: Option<&Arc<ShmClient>>,
    shared: &Arc<Shared>,
    start: Instant,
) -> Result<Vec<SenderOut>, LoadError> {
    let k = config.connections;
    let mut groups: Vec<Vec<Slot>> = (0..k).map(|_| Vec::new()).collect();
    for (i, (max_rate, ledger)) in fleet.into_iter().enumerate() {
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
        let t = Transport::new(config, shm)?;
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
    fatal.map_or(Ok(outs), Err)
}

/// What every send of one sender task goes through.
struct Link<'a> {
    transport: &'a Transport,
    control: &'a Control,
    shared: &'a Shared,
    start: Instant,
}

async fn sender(
    mut slots: Vec<Slot>,
    transport: Transport,
    control: Control,
    cfg: Arc<Config>,
    shared: Arc<Shared>,
    start: Instant,
) -> Result<SenderOut, LoadError> {
    let link = Link {
        transport: &transport,
        control: &control,
        shared: &shared,
        start,
    };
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
            send_next(&link, &cfg, slot, due, &mut out).await?;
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

/// Sends the slot's next batch (after a deliberately invalid copy of it, when
/// `--inject-invalid-every` says so) and moves the slot on.
async fn send_next(
    link: &Link<'_>,
    cfg: &Config,
    slot: &mut Slot,
    due: Option<Instant>,
    out: &mut SenderOut,
) -> Result<(), LoadError> {
    let mut len = cfg.batch as u64;
    if let Some(limit) = cfg.stop.samples {
        len = len.min(limit - slot.next_k);
    }
    let batch: Vec<Sample> = (slot.next_k..slot.next_k + len)
        .map(|k| slot.ledger.motion.sample(k))
        .collect();
    slot.batch_no += 1;
    if cfg.inject_invalid_every > 0 && slot.batch_no.is_multiple_of(cfg.inject_invalid_every) {
        send_invalid(link, cfg, slot, &batch, out).await?;
    }
    send_one(link, slot, &batch, due, out, true).await?;
    slot.next_k += len;
    if cfg.stop.samples.is_some_and(|l| slot.next_k >= l) {
        slot.done = true;
    }
    Ok(())
}

/// Sends an invalid copy of `batch` and checks that it is refused with the
/// status it must get.
async fn send_invalid(
    link: &Link<'_>,
    cfg: &Config,
    slot: &mut Slot,
    batch: &[Sample],
    out: &mut SenderOut,
) -> Result<(), LoadError> {
    let (bad, expect) = invalid_copy(
        batch,
        slot.ledger.last_t_ns,
        slot.max_rate,
        slot.batch_no / cfg.inject_invalid_every,
    );
    match send_one(link, slot, &bad, None, out, false).await? {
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
    Ok(())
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

/// Whether a batch ended up applied (`No` carries the status, 0 for no answer).
enum Applied {
    Yes,
    No(u16),
}

/// Sends one batch, books its outcome in the slot's ledger and the stats.
/// `valid`: a real batch (an unexpected rejection is a failure, and freshness
/// is probed) rather than a deliberately invalid one.
async fn send_one(
    link: &Link<'_>,
    slot: &mut Slot,
    batch: &[Sample],
    due: Option<Instant>,
    out: &mut SenderOut,
    valid: bool,
) -> Result<Applied, LoadError> {
    let n = batch.len() as u64;
    let before = slot.ledger.accepted;
    let watch = if valid {
        link.shared.watch[slot.index].as_ref()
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
    let outcome = link.transport.send_batch(&slot.ledger.id, batch).await;
    let done = Instant::now();
    out.requests += 1;
    out.stats.request(sent_at - link.start, done - sent_at);
    if let Some(due) = due {
        stats::record(
            &mut out.stats.latency_from_schedule,
            done.saturating_duration_since(due),
        );
    }
    slot.ledger.sent += n;
    link.shared.sent.fetch_add(n, Ordering::Relaxed);
    link.shared.requests.fetch_add(1, Ordering::Relaxed);
    let applied = match outcome {
        BatchOutcome::Accepted(resp) => accepted(slot, batch, &resp, out),
        BatchOutcome::Rejected { status, detail } => rejected(slot, n, status, detail, valid, out)?,
        BatchOutcome::Unknown { error } => unknown(link.control, slot, n, error, out).await?,
    };
    match applied {
        Applied::Yes => {
            slot.ledger.accept(batch);
            link.shared.accepted.fetch_add(n, Ordering::Relaxed);
        }
        Applied::No(_) => {
            slot.ledger.rejected += n;
            link.shared.rejected.fetch_add(n, Ordering::Relaxed);
            if let Some(q) = watch
                && let Ok(mut q) = q.lock()
            {
                q.pop_back();
            }
        }
    }
    Ok(applied)
}

/// A 200: the answer must acknowledge the whole batch and its last `t_ns`.
fn accepted(
    slot: &mut Slot,
    batch: &[Sample],
    resp: &IngestResponse,
    out: &mut SenderOut,
) -> Applied {
    let n = batch.len() as u64;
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

/// A refusal: fatal for 401/403, counted by reason, and a failure when a
/// valid batch got a 4xx other than 429.
fn rejected(
    slot: &mut Slot,
    n: u64,
    status: u16,
    detail: String,
    valid: bool,
    out: &mut SenderOut,
) -> Result<Applied, LoadError> {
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
    Ok(Applied::No(status))
}

/// No answer: whether the batch landed, found out by reading the stream (one
/// request in flight per stream, so `samples` tells).
async fn unknown(
    control: &Control,
    slot: &mut Slot,
    n: u64,
    error: String,
    out: &mut SenderOut,
) -> Result<Applied, LoadError> {
    out.failed += 1;
    out.transport_errors += 1;
    let before = slot.ledger.accepted;
    let kind = error.split(':').next().unwrap_or("error").to_string();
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
        return Ok(Applied::Yes);
    }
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
    Ok(Applied::No(0))
}
