//! [`Store`]: the redb database of stream snapshots — open, load, and the one
//! atomic, fsynced write; plus the serialised drain-and-write cycle that
//! [`crate::Flusher`] and [`crate::GroupCommitter`] share.

use crate::codec::{self, DecodeError};
use crate::error::{StoreError, db as db_err};
use orient_engine::{Engine, StreamId, StreamSnapshot};
use parking_lot::Mutex;
use redb::{Database, Durability, ReadableDatabase, ReadableTable, TableDefinition};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The database file's name inside the data directory.
pub const DB_FILE: &str = "orientd.redb";

/// The table layout this build reads and writes (stored in the `meta` table under
/// `"layout"`).
pub const LAYOUT_VERSION: u64 = 1;

/// Stream id → encoded [`StreamSnapshot`] (see [`crate::codec`]).
pub(crate) const STREAMS: TableDefinition<&str, &[u8]> = TableDefinition::new("streams");
/// Name → value: `"layout"` = [`LAYOUT_VERSION`].
pub(crate) const META: TableDefinition<&str, u64> = TableDefinition::new("meta");
const LAYOUT_KEY: &str = "layout";

/// What one [`Store::write`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WriteReport {
    /// Snapshots written.
    pub streams: usize,
    /// Ids deleted (including ids that had no record).
    pub deleted: usize,
    /// Bytes of encoded snapshot values written (keys and redb's own overhead
    /// not included).
    pub bytes: u64,
    /// Time to open the transaction, encode and insert (before the commit).
    pub encode: Duration,
    /// Time the commit took (the fsync(s)): the latency group commit adds.
    pub commit: Duration,
}

/// What one drain-and-write cycle ([`crate::Flusher::flush`] or a group-commit
/// round) did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FlushReport {
    /// Time to take the dirty streams' snapshots and the deleted ids out of the
    /// engine.
    pub drain: Duration,
    /// The write. All zero when nothing was dirty: then no transaction runs.
    pub written: WriteReport,
}

/// The outcome of [`Store::load_lenient`]: the readable streams and the
/// unreadable records.
#[derive(Debug, Clone, Default)]
pub struct Loaded {
    /// Every stream that decoded, sorted by id.
    pub streams: Vec<StreamSnapshot>,
    /// `(key, why)` for every record that did not.
    pub corrupt: Vec<(String, DecodeError)>,
}

/// The persistent store of stream snapshots: one redb database in the data
/// directory. `Sync`: share it as `Arc<Store>`; every method takes `&self`.
/// All methods block on disk I/O: call them from a dedicated thread or
/// `spawn_blocking`, never on an async executor's worker.
pub struct Store {
    db: Database,
    path: PathBuf,
    /// Held for the whole of a drain-and-write cycle, so cycles never overlap
    /// (the group-commit guarantee depends on it; see the crate docs). Holds the
    /// ids whose delete failed to commit, written first by the next cycle.
    drain: Mutex<Vec<String>>,
    /// Test hook: make the next `write` fail before it commits.
    #[cfg(test)]
    pub(crate) fail_next_write: std::sync::atomic::AtomicBool,
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Store")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Store {
    /// Opens (creating if needed) `dir` and `dir/orientd.redb`. After a crash
    /// redb recovers the last committed transaction here (which may take a
    /// while on a large file).
    ///
    /// Errors: [`StoreError::CreateDir`], [`StoreError::Open`] (also when
    /// another process has the database open), [`StoreError::UnsupportedLayout`],
    /// [`StoreError::Database`].
    pub fn open(dir: &Path) -> Result<Store, StoreError> {
        std::fs::create_dir_all(dir).map_err(|source| StoreError::CreateDir {
            dir: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join(DB_FILE);
        let db = Database::create(&path).map_err(|source| StoreError::Open {
            path: path.clone(),
            source,
        })?;
        let mut txn = db.begin_write().map_err(db_err)?;
        txn.set_durability(Durability::Immediate).map_err(db_err)?;
        {
            txn.open_table(STREAMS).map_err(db_err)?;
            let mut meta = txn.open_table(META).map_err(db_err)?;
            let found = meta.get(LAYOUT_KEY).map_err(db_err)?.map(|v| v.value());
            match found {
                None => {
                    meta.insert(LAYOUT_KEY, LAYOUT_VERSION).map_err(db_err)?;
                }
                Some(LAYOUT_VERSION) => {}
                Some(found) => {
                    return Err(StoreError::UnsupportedLayout {
                        found,
                        supported: LAYOUT_VERSION,
                    });
                }
            }
        }
        txn.commit().map_err(db_err)?;
        Ok(Store {
            db,
            path,
            drain: Mutex::new(Vec::new()),
            #[cfg(test)]
            fail_next_write: std::sync::atomic::AtomicBool::new(false),
        })
    }

    /// The database file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every persisted stream, sorted by id. The first record that cannot be
    /// decoded fails the whole load with [`StoreError::Corrupt`] (use
    /// [`Store::load_lenient`] to start with the readable ones).
    pub fn load_all(&self) -> Result<Vec<StreamSnapshot>, StoreError> {
        let mut out = Vec::new();
        self.for_each_record(|id, bytes| {
            let snap = codec::decode(id, bytes).map_err(|source| StoreError::Corrupt {
                id: id.to_string(),
                source,
            })?;
            out.push(snap);
            Ok(())
        })?;
        Ok(out)
    }

    /// Every persisted stream that decodes, and the keys of those that do not
    /// (with why). Fails only on a database error.
    pub fn load_lenient(&self) -> Result<Loaded, StoreError> {
        let mut out = Loaded::default();
        self.for_each_record(|id, bytes| {
            match codec::decode(id, bytes) {
                Ok(s) => out.streams.push(s),
                Err(e) => out.corrupt.push((id.to_string(), e)),
            }
            Ok(())
        })?;
        Ok(out)
    }

    fn for_each_record(
        &self,
        mut f: impl FnMut(&str, &[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        let txn = self.db.begin_read().map_err(db_err)?;
        let table = txn.open_table(STREAMS).map_err(db_err)?;
        for row in table.iter().map_err(db_err)? {
            let (k, v) = row.map_err(db_err)?;
            f(k.value(), v.value())?;
        }
        Ok(())
    }

    /// [`Store::load_all`], then [`Engine::restore`] of each (not marked
    /// dirty). Returns how many streams were restored; on an error nothing is
    /// restored.
    pub fn restore_into(&self, engine: &Engine) -> Result<usize, StoreError> {
        let all = self.load_all()?;
        let n = all.len();
        for s in all {
            engine.restore(s);
        }
        Ok(n)
    }

    /// Writes in one redb transaction, committed with
    /// [`Durability::Immediate`] (fsync before returning): first removes every
    /// id in `deleted`, then writes every snapshot (so a snapshot of a deleted
    /// id wins; of two snapshots of one id, the later). After a crash either
    /// all of it is on disk or none of it.
    ///
    /// Errors: [`StoreError::InvalidSnapshot`] (nothing written),
    /// [`StoreError::Database`] (the transaction is rolled back).
    pub fn write(
        &self,
        snapshots: &[StreamSnapshot],
        deleted: &[String],
    ) -> Result<WriteReport, StoreError> {
        if let Some((s, e)) = snapshots
            .iter()
            .find_map(|s| StreamId::parse(&s.id).err().map(|e| (s, e)))
        {
            return Err(StoreError::InvalidSnapshot {
                id: s.id.clone(),
                reason: e.to_string(),
            });
        }
        let start = Instant::now();
        let mut txn = self.db.begin_write().map_err(db_err)?;
        txn.set_durability(Durability::Immediate).map_err(db_err)?;
        let mut bytes = 0u64;
        {
            let mut table = txn.open_table(STREAMS).map_err(db_err)?;
            for id in deleted {
                table.remove(id.as_str()).map_err(db_err)?;
            }
            let mut buf = Vec::new();
            for s in snapshots {
                codec::encode_into(s, &mut buf);
                bytes += buf.len() as u64;
                table
                    .insert(s.id.as_str(), buf.as_slice())
                    .map_err(db_err)?;
            }
        }
        #[cfg(test)]
        if self
            .fail_next_write
            .swap(false, std::sync::atomic::Ordering::SeqCst)
        {
            // Dropping the transaction rolls it back.
            drop(txn);
            return Err(StoreError::Database(redb::Error::Io(
                std::io::Error::other("injected write failure"),
            )));
        }
        let encode = start.elapsed();
        let c = Instant::now();
        txn.commit().map_err(db_err)?;
        Ok(WriteReport {
            streams: snapshots.len(),
            deleted: deleted.len(),
            bytes,
            encode,
            commit: c.elapsed(),
        })
    }

    /// One drain-and-write cycle, serialised with every other: takes the ids
    /// deleted from `engine` (plus those whose delete failed last time), then its
    /// dirty snapshots — in that order, so that a delete that races with the
    /// drain is written by the next cycle, after, never undone by an older
    /// snapshot — and writes them in one [`Store::write`]. Nothing dirty: no
    /// transaction. On failure every drained stream is marked dirty again and
    /// the deletes are kept for the next cycle, so nothing is lost.
    pub(crate) fn flush_engine(&self, engine: &Engine) -> Result<FlushReport, StoreError> {
        let mut pending = self.drain.lock();
        let t0 = Instant::now();
        let mut deleted = std::mem::take(&mut *pending);
        deleted.extend(engine.take_deleted());
        let snapshots = engine.take_dirty();
        let drain = t0.elapsed();
        if deleted.is_empty() && snapshots.is_empty() {
            return Ok(FlushReport {
                drain,
                written: WriteReport::default(),
            });
        }
        match self.write(&snapshots, &deleted) {
            Ok(written) => Ok(FlushReport { drain, written }),
            Err(e) => {
                for s in &snapshots {
                    engine.mark_dirty(&s.id);
                }
                *pending = deleted;
                Err(e)
            }
        }
    }
}
