//! [`GroupCommitter`]: the `sync` durability mode — a request blocks (or is
//! called back) until a transaction holding its stream's state has been
//! fsynced, and concurrent requests share one transaction.

use crate::error::StoreError;
use crate::store::{FlushReport, Store};
use orient_engine::Engine;
use parking_lot::{Condvar, Mutex};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::mpsc;
use std::thread::JoinHandle;

/// Called once with a request's outcome, on the committer's thread. Keep it
/// short (send on a channel, wake a task): the next round waits for it. It may
/// call [`GroupCommitter::commit_with`], never the blocking
/// [`GroupCommitter::commit`] (that would wait on its own thread).
pub type CommitCallback = Box<dyn FnOnce(Result<(), StoreError>) + Send + 'static>;

/// Called after every round (after its callbacks), on the committer's thread,
/// for metrics. Keep it short, like a [`CommitCallback`].
pub type RoundObserver = Box<dyn FnMut(&RoundReport<'_>) + Send + 'static>;

/// One group-commit round, as seen by a [`RoundObserver`].
#[derive(Debug)]
pub struct RoundReport<'a> {
    /// Requests this round answered (sharing its one transaction).
    pub waiters: usize,
    /// What the round's drain-and-write did (its error is the one every
    /// request of the round got, inside [`StoreError::Group`]).
    pub outcome: Result<&'a FlushReport, &'a StoreError>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Running,
    /// Answer what is queued, then stop; refuse new requests.
    Stopping,
    Stopped,
}

struct Queue {
    waiting: Vec<CommitCallback>,
    state: State,
}

struct Shared {
    queue: Mutex<Queue>,
    /// Signalled when a request is queued or the state changes.
    wake: Condvar,
}

/// Group commit for the `sync` durability mode: [`GroupCommitter::commit`]
/// returns once a transaction that contains the stream's state as of the call
/// (or later) is on disk.
///
/// One thread (the leader) owns the rounds. A round takes every queued request,
/// drains the engine — its deleted ids and *every* dirty stream, which includes
/// each requester's stream — writes it all in one fsynced transaction, then
/// answers all the round's requests with its outcome. Requests that arrive
/// while a round is writing wait for the next round, so one fsync serves every
/// request that arrived during the previous one; there is no added delay.
///
/// Why this is enough: a caller's ingest set its stream's dirty flag before
/// the call. The round that answers the request starts after the request was
/// queued; either it finds the flag set and writes the state, or an earlier
/// drain cleared it — and drains are serialised by the [`Store`], so that
/// earlier drain had committed (or, failing, had set the flag again and
/// returned) before this round started. This holds as long as only
/// [`crate::Flusher`]s and `GroupCommitter`s of this store drain the engine.
pub struct GroupCommitter {
    shared: Arc<Shared>,
    store: Arc<Store>,
    engine: Arc<Engine>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for GroupCommitter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GroupCommitter")
            .field("store", &self.store)
            .field("state", &self.shared.queue.lock().state)
            .finish_non_exhaustive()
    }
}

impl GroupCommitter {
    /// Starts the leader thread (`orient-store-commit`).
    pub fn spawn(store: Arc<Store>, engine: Arc<Engine>) -> Result<Self, StoreError> {
        Self::start(store, engine, None)
    }

    /// As [`GroupCommitter::spawn`], calling `observer` after every round.
    pub fn spawn_with_observer(
        store: Arc<Store>,
        engine: Arc<Engine>,
        observer: RoundObserver,
    ) -> Result<Self, StoreError> {
        Self::start(store, engine, Some(observer))
    }

    fn start(
        store: Arc<Store>,
        engine: Arc<Engine>,
        observer: Option<RoundObserver>,
    ) -> Result<Self, StoreError> {
        let shared = Arc::new(Shared {
            queue: Mutex::new(Queue {
                waiting: Vec::new(),
                state: State::Running,
            }),
            wake: Condvar::new(),
        });
        let thread = {
            let (shared, store, engine) = (shared.clone(), store.clone(), engine.clone());
            std::thread::Builder::new()
                .name("orient-store-commit".into())
                .spawn(move || leader(&shared, &store, &engine, observer))
                .map_err(StoreError::Spawn)?
        };
        Ok(Self {
            shared,
            store,
            engine,
            thread: Some(thread),
        })
    }

    /// Blocks until a transaction containing every change made in the engine
    /// before this call (or later state) has been committed to disk, sharing
    /// that transaction with every concurrent caller: a round writes every
    /// dirty stream and every delete. Safe from any number of threads (e.g.
    /// tokio's `spawn_blocking`); also serves a periodic or final flush while
    /// the committer runs.
    ///
    /// Errors: [`StoreError::Group`] (the round's write failed; the state stays
    /// dirty and a later round retries it), [`StoreError::Stopped`].
    pub fn commit(&self) -> Result<(), StoreError> {
        let (tx, rx) = mpsc::sync_channel(1);
        self.commit_with(Box::new(move |r| {
            // The receiver only goes away if the caller is gone.
            let _ = tx.send(r);
        }));
        rx.recv().unwrap_or(Err(StoreError::Stopped))
    }

    /// The non-blocking form of [`GroupCommitter::commit`]: queues the request
    /// and returns at once; `done` is called exactly once with the outcome, on
    /// the committer's thread (or on this thread, with
    /// [`StoreError::Stopped`], if the committer has stopped). For an async
    /// caller: send the outcome on a oneshot channel and await it.
    pub fn commit_with(&self, done: CommitCallback) {
        let mut q = self.shared.queue.lock();
        if q.state != State::Running {
            drop(q);
            done(Err(StoreError::Stopped));
            return;
        }
        q.waiting.push(done);
        drop(q);
        self.shared.wake.notify_one();
    }

    /// Stops the committer: answers the requests already queued, refuses new
    /// ones ([`StoreError::Stopped`]), joins the thread, then flushes whatever
    /// is still dirty in the engine (the clean-shutdown flush) and returns that
    /// flush's report.
    pub fn shutdown(mut self) -> Result<FlushReport, StoreError> {
        self.stop();
        self.store.flush_engine(&self.engine)
    }

    fn stop(&mut self) {
        {
            let mut q = self.shared.queue.lock();
            if q.state == State::Running {
                q.state = State::Stopping;
            }
        }
        self.shared.wake.notify_all();
        if let Some(t) = self.thread.take() {
            // A panic on the leader thread has already been turned into
            // `Stopped` answers by its guard.
            let _ = t.join();
        }
    }
}

impl Drop for GroupCommitter {
    /// As [`GroupCommitter::shutdown`] without the final flush.
    fn drop(&mut self) {
        self.stop();
    }
}

/// Marks the committer stopped and answers every queued request with
/// [`StoreError::Stopped`] when the leader exits, normally or by a panic.
struct StopGuard<'a>(&'a Shared);

impl Drop for StopGuard<'_> {
    fn drop(&mut self) {
        let orphans = {
            let mut q = self.0.queue.lock();
            q.state = State::Stopped;
            std::mem::take(&mut q.waiting)
        };
        for done in orphans {
            let _ = catch_unwind(AssertUnwindSafe(move || done(Err(StoreError::Stopped))));
        }
    }
}

fn leader(shared: &Shared, store: &Store, engine: &Engine, mut observer: Option<RoundObserver>) {
    let _guard = StopGuard(shared);
    let mut spare = Vec::new();
    loop {
        let round = {
            let mut q = shared.queue.lock();
            while q.waiting.is_empty() && q.state == State::Running {
                shared.wake.wait(&mut q);
            }
            if q.waiting.is_empty() {
                return; // Stopping, and nothing left to answer.
            }
            std::mem::replace(&mut q.waiting, std::mem::take(&mut spare))
        };
        let outcome = catch_unwind(AssertUnwindSafe(|| store.flush_engine(engine)))
            .unwrap_or(Err(StoreError::Panicked {
                during: "a group-commit write",
            }))
            .map_err(Arc::new);
        let waiters = round.len();
        let mut round = round;
        for done in round.drain(..) {
            let r = match &outcome {
                Ok(_) => Ok(()),
                Err(e) => Err(StoreError::Group(e.clone())),
            };
            let _ = catch_unwind(AssertUnwindSafe(move || done(r)));
        }
        spare = round;
        if let Some(obs) = observer.as_mut() {
            let report = RoundReport {
                waiters,
                outcome: outcome.as_ref().map_err(|e| &**e),
            };
            let _ = catch_unwind(AssertUnwindSafe(|| obs(&report)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use orient_engine::{EngineConfig, RawStreamConfig, Sample, StreamId};
    use std::sync::atomic::Ordering;

    fn setup() -> (tempfile::TempDir, Arc<Store>, Arc<Engine>) {
        let dir = tempfile::tempdir().unwrap();
        let store = Arc::new(Store::open(dir.path()).unwrap());
        let e = Arc::new(Engine::new(EngineConfig::default(), Vec::new()));
        e.put(&StreamId::parse("a").unwrap(), &RawStreamConfig::default())
            .unwrap();
        (dir, store, e)
    }

    #[test]
    fn a_failed_round_fails_its_requests_and_the_next_round_retries() {
        let (_dir, store, e) = setup();
        let gc = GroupCommitter::spawn(store.clone(), e.clone()).unwrap();
        store.fail_next_write.store(true, Ordering::SeqCst);
        let err = gc.commit().unwrap_err();
        assert!(matches!(err, StoreError::Group(_)), "{err:?}");
        assert!(matches!(err.root(), StoreError::Database(_)), "{err:?}");
        assert!(store.load_all().unwrap().is_empty());
        // Nothing new was ingested, yet the retry writes the stream.
        gc.commit().unwrap();
        assert_eq!(store.load_all().unwrap().len(), 1);
    }

    #[test]
    fn requests_after_stop_are_refused_and_callbacks_still_called() {
        let (_dir, store, e) = setup();
        let mut gc = GroupCommitter::spawn(store, e.clone()).unwrap();
        e.ingest("a", &[Sample::gyro(1, [0.0; 3])]).unwrap();
        gc.commit().unwrap();
        gc.stop();
        assert!(matches!(gc.commit(), Err(StoreError::Stopped)));
        let (tx, rx) = mpsc::channel();
        gc.commit_with(Box::new(move |r| tx.send(r).unwrap()));
        assert!(matches!(rx.recv().unwrap(), Err(StoreError::Stopped)));
    }

    #[test]
    fn a_panicking_callback_does_not_stop_the_committer() {
        let (_dir, store, e) = setup();
        let gc = GroupCommitter::spawn(store, e).unwrap();
        gc.commit_with(Box::new(|_| panic!("callback panics")));
        gc.commit().unwrap();
        gc.commit().unwrap();
    }
}
