//! Freshness: how long after a batch is sent its effect is visible to a
//! reader. A few watched streams spread over the fleet each get a queue of
//! [`Pending`] probes (pushed by the sender, see `sender.rs`); over HTTP one
//! task per watched stream polls `GET attitude`, over shared memory one
//! subscriber of the all-streams attitude service serves them all.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::task::JoinSet;

use crate::config::{Config, TransportKind};
use crate::error::LoadError;
use crate::run::Shared;
use crate::shm;
use crate::stats::{self, TaskStats};
use crate::transport::Control;

/// A freshness probe: the stream's `samples` once the batch is applied, and
/// when the batch was sent.
pub(crate) struct Pending {
    pub(crate) cum: u64,
    pub(crate) sent: Instant,
}

/// The watched streams: `f` indices spread evenly over `n` streams.
pub(crate) fn watched(n: usize, f: usize) -> Vec<usize> {
    (0..f).map(|j| j * n / f).collect()
}

/// A freshness queue for each watched stream index, `None` for the others.
pub(crate) fn queues(n: usize, watched: &[usize]) -> Vec<Option<Mutex<VecDeque<Pending>>>> {
    (0..n)
        .map(|i| watched.contains(&i).then(|| Mutex::new(VecDeque::new())))
        .collect()
}

/// The reader tasks: what each returns is its freshness histogram and its
/// error count.
pub(crate) type Readers = JoinSet<(TaskStats, u64)>;

/// Starts the readers of the `watched` streams (`ids` and `keys` by stream
/// index); over shared memory, returns once subscribed, so that no update of
/// the first batch is missed.
pub(crate) async fn start(
    config: &Config,
    watched: &[usize],
    ids: &[String],
    keys: &[u64],
    shared: &Arc<Shared>,
) -> Result<Readers, LoadError> {
    let mut readers = JoinSet::new();
    if config.transport == TransportKind::Shm {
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
            let _ = ready_rx.await;
        }
    } else {
        for &i in watched {
            let c = Control::dedicated(config)?;
            readers.spawn(reader(
                i,
                ids[i].clone(),
                c,
                shared.clone(),
                config.poll_interval,
            ));
        }
    }
    Ok(readers)
}

/// Lets the readers see the last batches (at most 2 s, unless `drain` is
/// false: the run failed), then stops them and merges what they measured.
pub(crate) async fn finish(mut readers: Readers, shared: &Shared, drain: bool) -> (TaskStats, u64) {
    let drain_until = Instant::now() + Duration::from_secs(2);
    while drain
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
    let mut stats = TaskStats::default();
    let mut errors = 0;
    while let Some(r) = readers.join_next().await {
        if let Ok((s, e)) = r {
            stats.merge(&s);
            errors += e;
        }
    }
    (stats, errors)
}

/// Records, for each probe of stream `index` whose batch the daemon's count
/// `samples` includes, the time from its send to `now`, and drops it.
fn observe(shared: &Shared, index: usize, samples: u64, now: Instant, stats: &mut TaskStats) {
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
                observe(&shared, index, doc.samples, Instant::now(), &mut stats);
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
        |index, samples, now| observe(&shared, index, samples, now, &mut stats),
    );
    match r {
        Ok(errors) => (stats, errors),
        Err(e) => {
            eprintln!("orient-load: shm freshness reader: {e}");
            (stats, 1)
        }
    }
}
