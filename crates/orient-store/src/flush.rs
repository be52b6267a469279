//! [`Flusher`]: drains an engine's changes into the store in one write (the
//! `snapshot` durability mode's periodic flush, and every mode's shutdown
//! flush).

use crate::error::StoreError;
use crate::store::{FlushReport, Store};
use orient_engine::Engine;
use std::sync::Arc;

/// Writes everything an [`Engine`] changed since the last flush: the ids it
/// deleted and a snapshot of every dirty stream, in one atomic, fsynced
/// transaction ([`Store::write`]).
///
/// Flushes (from any number of `Flusher`s and [`crate::GroupCommitter`]s on one
/// [`Store`]) are serialised by the store, so they may run from any thread.
/// The engine must not be drained by anything else (no other caller of
/// [`Engine::take_dirty`] / [`Engine::take_deleted`]): a change drained
/// elsewhere would be acknowledged by a group commit without being on disk.
#[derive(Debug, Clone)]
pub struct Flusher {
    store: Arc<Store>,
}

impl Flusher {
    /// A flusher writing to `store`.
    #[must_use]
    pub fn new(store: Arc<Store>) -> Self {
        Self { store }
    }

    /// Drains `engine` and writes what changed. With nothing changed no
    /// transaction runs (the report's `written` is all zero). On failure every
    /// drained stream is marked dirty again ([`Engine::mark_dirty`]) and the
    /// drained deletes are kept for the next flush, so the next successful
    /// flush writes them; the error is returned.
    ///
    /// Blocks on disk I/O (fsync): call it from a dedicated thread or
    /// `spawn_blocking`.
    pub fn flush(&self, engine: &Engine) -> Result<FlushReport, StoreError> {
        self.store.flush_engine(engine)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use orient_engine::{EngineConfig, RawStreamConfig, Sample, StreamId};
    use std::sync::atomic::Ordering;

    fn engine() -> Engine {
        Engine::new(EngineConfig::default(), Vec::new())
    }

    fn put(e: &Engine, id: &str) {
        e.put(&StreamId::parse(id).unwrap(), &RawStreamConfig::default())
            .unwrap();
    }

    #[test]
    fn failed_flush_keeps_snapshots_and_deletes_for_the_next() {
        let dir = tempfile::tempdir().unwrap();
        let store = Arc::new(Store::open(dir.path()).unwrap());
        let f = Flusher::new(store.clone());
        let e = engine();
        put(&e, "a");
        put(&e, "b");
        let r = f.flush(&e).unwrap();
        assert_eq!((r.written.streams, r.written.deleted), (2, 0));

        e.ingest("a", &[Sample::gyro(5, [0.0, 0.0, 1.0])]).unwrap();
        e.delete("b").unwrap();
        store.fail_next_write.store(true, Ordering::SeqCst);
        assert!(f.flush(&e).is_err());
        // Nothing of the failed write is on disk.
        let on_disk = store.load_all().unwrap();
        assert_eq!(on_disk.len(), 2);
        assert_eq!(on_disk[0].counters.accepted, 0);

        // The next flush writes both the change and the delete.
        let r = f.flush(&e).unwrap();
        assert_eq!((r.written.streams, r.written.deleted), (1, 1));
        let on_disk = store.load_all().unwrap();
        assert_eq!(on_disk.len(), 1);
        assert_eq!(on_disk[0].id, "a");
        assert_eq!(on_disk[0].counters.accepted, 1);
        assert_eq!(on_disk[0], e.snapshot("a").unwrap(), "history included");

        // A failed incremental write: its rows are retried with the next.
        let more = |from: u64| -> Vec<Sample> {
            (from..from + 3)
                .map(|k| Sample::gyro(10 + k, [0.1, 0.0, 0.2]))
                .collect()
        };
        e.ingest("a", &more(0)).unwrap();
        store.fail_next_write.store(true, Ordering::SeqCst);
        assert!(f.flush(&e).is_err());
        e.ingest("a", &more(3)).unwrap();
        f.flush(&e).unwrap();
        assert_eq!(store.load_all().unwrap(), vec![e.snapshot("a").unwrap()]);
        assert_eq!(e.snapshot("a").unwrap().history.len(), 7);

        // Nothing left: no transaction.
        let r = f.flush(&e).unwrap();
        assert_eq!(r.written, Default::default());
    }
}
