//! The durability driver: connects the engine to the store (orient-store,
//! redb) according to `--durability`.
//!
//! - `none`: nothing is opened or written.
//! - `snapshot`: a thread (`orientd-snapshot`) drains the engine's dirty
//!   streams every `--snapshot-interval-ms` and writes them in one fsynced
//!   transaction. Each stream's snapshot is taken under its lock, so the disk
//!   only ever holds states a stream really had.
//! - `sync`: every mutating request waits for a group commit (orient-store's
//!   `GroupCommitter`): concurrent requests share one transaction and fsync.
//!
//! In `snapshot` and `sync` a clean shutdown writes everything still dirty.
//!
//! When a write fails (disk full, read-only, I/O error) the daemon serves on
//! from memory: the changed streams stay dirty, `orientd_persist_errors`
//! counts the failed writes, [`Persistence::write_failure`] (and so
//! `/readyz`) reports the failure until a write succeeds again, and the
//! store reopens its database before the next attempt (orient-store), so
//! writing resumes by itself once the disk allows it. In `sync` mode each
//! request whose change could not be made durable is answered 503.

use crate::config::{Config, Durability};
use crate::error::ApiError;
use crate::metrics::Metrics;
use anyhow::Context;
use orient_engine::Engine;
use orient_store::{Flusher, GroupCommitter, Store};
use parking_lot::{Condvar, Mutex, RwLock};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

struct SnapshotLoop {
    flusher: Flusher,
    engine: Arc<Engine>,
    /// `true` once shutdown is requested; the condvar wakes the loop early.
    stop: Arc<(Mutex<bool>, Condvar)>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

enum Inner {
    None,
    Snapshot(SnapshotLoop),
    /// `None` after shutdown.
    Sync(RwLock<Option<GroupCommitter>>),
}

/// The durability driver of one daemon.
pub struct Persistence {
    inner: Inner,
    health: Arc<Health>,
}

/// Whether the last write failed, and why (`None`: it succeeded, or none ran).
#[derive(Default)]
struct Health {
    failure: Mutex<Option<Failure>>,
}

struct Failure {
    error: String,
    /// Failed writes since the last success.
    count: u64,
}

impl Health {
    /// Counts one write's outcome: a failure is logged when writing starts
    /// failing (and every 100th time after), the recovery once.
    fn record(
        &self,
        metrics: &Metrics,
        r: Result<&orient_store::FlushReport, &orient_store::StoreError>,
        h: &prometheus_client::metrics::histogram::Histogram,
    ) {
        let mut failure = self.failure.lock();
        match r {
            Ok(rep) => {
                if rep.written.streams + rep.written.deleted > 0 {
                    let t = rep.drain + rep.written.encode + rep.written.commit;
                    h.observe(t.as_secs_f64());
                    metrics.snapshot_streams.inc_by(rep.written.streams as u64);
                }
                if let Some(f) = failure.take() {
                    tracing::info!(failed_writes = f.count, "writing state resumed");
                }
            }
            Err(e) => {
                metrics.persist_errors.inc();
                let f = failure.get_or_insert(Failure {
                    error: String::new(),
                    count: 0,
                });
                f.error = e.to_string();
                f.count += 1;
                if f.count % 100 == 1 {
                    tracing::error!(error = %e, failed_writes = f.count, "writing state failed; serving from memory, will retry");
                }
            }
        }
    }
}

impl Persistence {
    /// Opens the store in the data dir (per the durability mode), restores
    /// every persisted stream into `engine`, and starts the background writer.
    pub fn open(
        config: &Config,
        engine: Arc<Engine>,
        metrics: Arc<Metrics>,
    ) -> anyhow::Result<Self> {
        if config.durability == Durability::None {
            return Ok(Self::none());
        }
        let health = Arc::new(Health::default());
        let store = Arc::new(Store::open(&config.data_dir).with_context(|| {
            format!("opening the state store in {}", config.data_dir.display())
        })?);
        let n = store
            .restore_into(&engine)
            .with_context(|| format!("loading state from {}", store.path().display()))?;
        tracing::info!(streams = n, path = %store.path().display(), "state restored");
        let inner = match config.durability {
            Durability::None => Inner::None,
            Durability::Snapshot => {
                let stop = Arc::new((Mutex::new(false), Condvar::new()));
                let flusher = Flusher::new(store);
                let thread = spawn_snapshot_loop(
                    flusher.clone(),
                    engine.clone(),
                    (metrics, health.clone()),
                    config.snapshot_interval,
                    stop.clone(),
                )?;
                Inner::Snapshot(SnapshotLoop {
                    flusher,
                    engine,
                    stop,
                    thread: Mutex::new(Some(thread)),
                })
            }
            Durability::Sync => {
                let (m, hl) = (metrics.clone(), health.clone());
                let committer = GroupCommitter::spawn_with_observer(
                    store,
                    engine,
                    Box::new(move |round: &orient_store::RoundReport<'_>| {
                        hl.record(&m, round.outcome, &m.commit_duration);
                    }),
                )
                .context("starting the group committer")?;
                Inner::Sync(RwLock::new(Some(committer)))
            }
        };
        Ok(Self { inner, health })
    }

    /// Memory only (`--durability none`).
    fn none() -> Self {
        Self {
            inner: Inner::None,
            health: Arc::default(),
        }
    }

    /// Why the last write of state failed, with how many failed in a row;
    /// `None` once one succeeds (and in `none` mode).
    #[must_use]
    pub fn write_failure(&self) -> Option<String> {
        self.health.failure.lock().as_ref().map(|f| {
            format!(
                "{} failed writes of state in a row, the last: {}",
                f.count, f.error
            )
        })
    }

    /// Called after a request changed (or deleted) streams; in `sync` mode
    /// returns only once every change made before the call is on disk (one
    /// commit round writes every dirty stream, so no id is needed).
    pub async fn after_write(&self) -> Result<(), ApiError> {
        let Inner::Sync(committer) = &self.inner else {
            return Ok(());
        };
        let (tx, rx) = tokio::sync::oneshot::channel();
        match committer.read().as_ref() {
            Some(c) => c.commit_with(Box::new(move |r| {
                let _ = tx.send(r);
            })),
            None => {
                return Err(ApiError::Unavailable(
                    "shutting down: not accepting writes".into(),
                ));
            }
        }
        match rx.await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(ApiError::Unavailable(format!(
                "the change was applied but could not be made durable: {e}"
            ))),
            Err(_) => Err(ApiError::Unavailable(
                "the committer stopped before answering".into(),
            )),
        }
    }

    /// Writes everything still dirty and stops the background writer.
    pub fn shutdown(&self) -> anyhow::Result<()> {
        match &self.inner {
            Inner::None => Ok(()),
            Inner::Snapshot(s) => {
                *s.stop.0.lock() = true;
                s.stop.1.notify_all();
                if let Some(t) = s.thread.lock().take() {
                    let _ = t.join();
                }
                s.flusher.flush(&s.engine).context("final state flush")?;
                Ok(())
            }
            Inner::Sync(c) => {
                if let Some(c) = c.write().take() {
                    c.shutdown().context("final state flush")?;
                }
                Ok(())
            }
        }
    }
}

fn spawn_snapshot_loop(
    flusher: Flusher,
    engine: Arc<Engine>,
    (metrics, health): (Arc<Metrics>, Arc<Health>),
    interval: Duration,
    stop: Arc<(Mutex<bool>, Condvar)>,
) -> anyhow::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("orientd-snapshot".into())
        .spawn(move || {
            loop {
                {
                    let mut stopped = stop.0.lock();
                    if !*stopped {
                        stop.1.wait_for(&mut stopped, interval);
                    }
                    if *stopped {
                        return; // the final flush is shutdown()'s
                    }
                }
                let r = flusher.flush(&engine);
                health.record(&metrics, r.as_ref(), &metrics.snapshot_duration);
            }
        })
        .context("starting the snapshot thread")
}
