//! [`Store`]: the redb database of stream snapshots — open, load, and the one
//! atomic, fsynced, incremental write; plus the serialised drain-and-write
//! cycle that [`crate::Flusher`] and [`crate::GroupCommitter`] share.

use crate::codec::{self, DecodeError, HistoryRow};
use crate::error::{StoreError, db as db_err};
use orient_engine::{Engine, StreamId, StreamSnapshot};
use parking_lot::{Mutex, RwLock};
use redb::{
    Database, Durability, ReadableDatabase, ReadableTable, StorageError, Table, TableDefinition,
};
use std::cmp::Ordering;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The database file's name inside the data directory.
pub const DB_FILE: &str = "orientd.redb";

/// The table layout this build reads and writes (stored in the `meta` table under
/// `"layout"`).
pub const LAYOUT_VERSION: u64 = 2;

/// Stream id → its encoded state record (see [`crate::codec`]).
pub(crate) const STREAMS: TableDefinition<&str, &[u8]> = TableDefinition::new("streams");
/// (stream id, t_ns) → one encoded history entry (see [`crate::codec`]); a
/// stream's rows are one contiguous key range, oldest first.
pub(crate) const HISTORY: TableDefinition<(&str, u64), &[u8]> = TableDefinition::new("history");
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
    /// Bytes of encoded values written: each state record, plus
    /// [`codec::HISTORY_ROW_BYTES`] per history row appended (keys, deleted
    /// rows and redb's own overhead not included).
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
    /// `None` only between closing the database after a failed write and
    /// opening it again (see [`Store::write`]).
    db: RwLock<Option<Database>>,
    /// Set when a write failed in redb: redb then fails every later operation
    /// (it latches an I/O error), so the next write closes and reopens the
    /// database first, which recovers the last commit.
    reopen: std::sync::atomic::AtomicBool,
    path: PathBuf,
    /// Held for the whole of a drain-and-write cycle, so cycles never overlap
    /// (the group-commit guarantee depends on it; see the crate docs). Holds the
    /// ids whose delete failed to commit, written first by the next cycle.
    drain: Mutex<Vec<String>>,
    /// What is on disk per stream id, as this store verified it (loaded it
    /// or wrote it); a stream missing here is written in full. Locked for the whole of a
    /// write (from the transaction's start until the map is updated after its
    /// commit) and of a load, so it always describes the last commit.
    on_disk: Mutex<HashMap<String, OnDisk>>,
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

/// Opens (or creates) the database file.
fn open_db(path: &Path) -> Result<Database, StoreError> {
    Database::create(path).map_err(|source| StoreError::Open {
        path: path.to_path_buf(),
        source,
    })
}

/// The error while the database is closed (between a failed write and a
/// successful reopen).
fn closed() -> StoreError {
    StoreError::Database(redb::Error::DatabaseClosed)
}

/// What the last commit left on disk for one stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct OnDisk {
    epoch: u64,
    /// `None`: no history rows.
    rows: Option<Rows>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rows {
    oldest_t_ns: u64,
    newest_t_ns: u64,
    /// The newest row's bytes: a snapshot continues what is on disk only if it
    /// holds exactly this entry at `newest_t_ns`.
    newest: HistoryRow,
}

impl OnDisk {
    /// What writing `s` in full leaves on disk.
    fn of(s: &StreamSnapshot) -> Self {
        let rows = match (s.history.first(), s.history.last()) {
            (Some(first), Some(last)) => Some(Rows {
                oldest_t_ns: first.t_ns,
                newest_t_ns: last.t_ns,
                newest: codec::encode_row(&s.id, last),
            }),
            _ => None,
        };
        Self {
            epoch: s.epoch,
            rows,
        }
    }
}

/// How one snapshot's history is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plan {
    /// Delete every row of the stream, then insert all of the snapshot's.
    Full,
    /// The rows on disk are a part of the snapshot's history: delete those
    /// older than `delete_before` (if any), insert the entries from index
    /// `append_from` on.
    Incremental {
        delete_before: Option<u64>,
        append_from: usize,
    },
}

/// Whether `s` continues what is on disk: the same incarnation (epoch), a kept
/// window that starts no earlier than the rows on disk, and the newest row on
/// disk present, bit for bit, in `s`. Anything else (unknown to this store,
/// replaced, colliding epochs from another engine, an older snapshot) is
/// written in full.
fn plan(known: Option<&OnDisk>, s: &StreamSnapshot) -> Plan {
    let Some(d) = known.filter(|d| d.epoch == s.epoch) else {
        return Plan::Full;
    };
    let Some(rows) = d.rows else {
        return Plan::Incremental {
            delete_before: None,
            append_from: 0,
        };
    };
    let Some(first) = s.history.first().filter(|f| f.t_ns >= rows.oldest_t_ns) else {
        return Plan::Full;
    };
    let i = s.history.partition_point(|e| e.t_ns < rows.newest_t_ns);
    match s.history.get(i) {
        Some(e) if e.t_ns == rows.newest_t_ns && codec::encode_row(&s.id, e) == rows.newest => {
            Plan::Incremental {
                delete_before: (first.t_ns > rows.oldest_t_ns).then_some(first.t_ns),
                append_from: i + 1,
            }
        }
        _ => Plan::Full,
    }
}

/// Deletes `id`'s history rows older than `before`, or all of them.
fn delete_rows(
    history: &mut Table<(&str, u64), &[u8]>,
    id: &str,
    before: Option<u64>,
) -> Result<(), StoreError> {
    match before {
        Some(t) => history.retain_in((id, 0u64)..(id, t), |_, _| false),
        None => history.retain_in((id, 0u64)..=(id, u64::MAX), |_, _| false),
    }
    .map_err(db_err)
}

type HistoryRange<'a> = std::iter::Peekable<redb::Range<'a, (&'static str, u64), &'static [u8]>>;
type RowGuards<'a> = (
    redb::AccessGuard<'a, (&'static str, u64)>,
    redb::AccessGuard<'a, &'static [u8]>,
);

/// The next history row (the caller has peeked that there is one).
fn next_row<'a>(rows: &mut HistoryRange<'a>) -> Result<RowGuards<'a>, StoreError> {
    match rows.next() {
        Some(r) => r.map_err(db_err),
        None => Err(db_err(StorageError::Corrupted(
            "history rows ended while being read".into(),
        ))),
    }
}

/// How the next history row's stream id compares with `id` (`None`: no rows
/// left).
fn next_cmp(rows: &mut HistoryRange<'_>, id: &str) -> Result<Option<Ordering>, StoreError> {
    match rows.peek() {
        None => Ok(None),
        Some(Ok((k, _))) => Ok(Some(k.value().0.cmp(id))),
        Some(Err(_)) => next_row(rows).map(|_| None),
    }
}

/// Consumes every row of the next row's stream id: returns that id and how
/// many rows it had.
fn skip_id(rows: &mut HistoryRange<'_>) -> Result<(String, u64), StoreError> {
    let (k, _) = next_row(rows)?;
    let id = k.value().0.to_string();
    let mut n = 1;
    while next_cmp(rows, &id)? == Some(Ordering::Equal) {
        next_row(rows)?;
        n += 1;
    }
    Ok((id, n))
}

/// Reports history rows of `id` that have no state record.
fn orphan_found(
    on_disk: &mut HashMap<String, OnDisk>,
    f: &mut impl FnMut(&str, Result<StreamSnapshot, DecodeError>) -> Result<(), StoreError>,
    id: &str,
    n: u64,
) -> Result<(), StoreError> {
    on_disk.remove(id);
    f(
        id,
        Err(DecodeError::Invalid {
            field: "history",
            reason: format!("{n} history rows without a stream record"),
        }),
    )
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
        let db = open_db(&path)?;
        let mut txn = db.begin_write().map_err(db_err)?;
        txn.set_durability(Durability::Immediate).map_err(db_err)?;
        {
            txn.open_table(STREAMS).map_err(db_err)?;
            txn.open_table(HISTORY).map_err(db_err)?;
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
            db: RwLock::new(Some(db)),
            reopen: std::sync::atomic::AtomicBool::new(false),
            path,
            drain: Mutex::new(Vec::new()),
            on_disk: Mutex::new(HashMap::new()),
            #[cfg(test)]
            fail_next_write: std::sync::atomic::AtomicBool::new(false),
        })
    }

    /// The database file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every persisted stream (its state record joined with its history
    /// rows), sorted by id. The first stream that cannot be decoded (its
    /// record, any of its rows, or rows that are not exactly its kept range)
    /// and any history rows without a record fail the whole load with
    /// [`StoreError::Corrupt`] (use [`Store::load_lenient`] to start with the
    /// readable ones).
    pub fn load_all(&self) -> Result<Vec<StreamSnapshot>, StoreError> {
        let mut out = Vec::new();
        self.for_each_stream(|id, r| {
            out.push(r.map_err(|source| StoreError::Corrupt {
                id: id.to_string(),
                source,
            })?);
            Ok(())
        })?;
        Ok(out)
    }

    /// Every persisted stream that decodes, and the keys of those that do not
    /// (with why; including ids that have history rows but no record). Fails
    /// only on a database error.
    pub fn load_lenient(&self) -> Result<Loaded, StoreError> {
        let mut out = Loaded::default();
        self.for_each_stream(|id, r| {
            match r {
                Ok(s) => out.streams.push(s),
                Err(e) => out.corrupt.push((id.to_string(), e)),
            }
            Ok(())
        })?;
        Ok(out)
    }

    /// Walks the `streams` and `history` tables together, in key order (both
    /// are sorted by stream id first), and calls `f` once per id with its
    /// reassembled snapshot or why it is unreadable, in id order. Records
    /// what it read in `on_disk` (under that lock, so no write commits
    /// between the read and the update).
    fn for_each_stream(
        &self,
        mut f: impl FnMut(&str, Result<StreamSnapshot, DecodeError>) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        let mut on_disk = self.on_disk.lock();
        let db = self.db.read();
        let txn = db
            .as_ref()
            .ok_or_else(closed)?
            .begin_read()
            .map_err(db_err)?;
        let streams = txn.open_table(STREAMS).map_err(db_err)?;
        let history = txn.open_table(HISTORY).map_err(db_err)?;
        let mut rows = history.iter().map_err(db_err)?.peekable();

        for rec in streams.iter().map_err(db_err)? {
            let (k, v) = rec.map_err(db_err)?;
            let id = k.value();
            while next_cmp(&mut rows, id)? == Some(Ordering::Less) {
                let (orphan, n) = skip_id(&mut rows)?;
                orphan_found(&mut on_disk, &mut f, &orphan, n)?;
            }
            let record = codec::decode(id, v.value());
            let mut entries = Vec::new();
            let mut bad_row = None;
            while next_cmp(&mut rows, id)? == Some(Ordering::Equal) {
                let (rk, rv) = next_row(&mut rows)?;
                if bad_row.is_none() {
                    match codec::decode_row(id, rk.value().1, rv.value()) {
                        Ok(e) => entries.push(e),
                        Err(e) => bad_row = Some(e),
                    }
                }
            }
            let snap = record.and_then(|r| match bad_row {
                Some(e) => Err(e),
                None => r.with_history(entries),
            });
            match &snap {
                Ok(s) => on_disk.insert(id.to_string(), OnDisk::of(s)),
                Err(_) => on_disk.remove(id),
            };
            f(id, snap)?;
        }
        while rows.peek().is_some() {
            let (orphan, n) = skip_id(&mut rows)?;
            orphan_found(&mut on_disk, &mut f, &orphan, n)?;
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
    /// id in `deleted` (its record and its history rows), then writes every
    /// snapshot (so a snapshot of a deleted id wins; of two snapshots of one
    /// id, the later). After a crash either all of it is on disk or none of it.
    ///
    /// A snapshot's state record is always rewritten; of its history only the
    /// entries newer than the stream's newest row on disk are inserted, and
    /// the rows older than its oldest entry deleted — when it continues what is
    /// on disk (same [`StreamSnapshot::epoch`], and the newest row on disk is
    /// one of its entries, bit for bit). Otherwise (a new or replaced stream,
    /// or anything this store cannot vouch for) all of the stream's rows are
    /// deleted and all of its entries inserted.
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
        let mut on_disk = self.on_disk.lock();
        self.reopen_after_failure()?;
        // What this write leaves on disk, per id (`None`: nothing).
        let mut after: HashMap<&str, Option<OnDisk>> = HashMap::new();
        let r = self.write_txn(snapshots, deleted, &on_disk, &mut after);
        if let Err(StoreError::Database(_)) = &r {
            self.reopen
                .store(true, std::sync::atomic::Ordering::Release);
        }
        match &r {
            Ok(_) => {
                for (id, d) in after {
                    match d {
                        Some(d) => on_disk.insert(id.to_string(), d),
                        None => on_disk.remove(id),
                    };
                }
            }
            // Whether a failed commit reached the disk is unknown: forget
            // these ids, so the next write reads what is there.
            Err(_) => {
                for id in after.keys() {
                    on_disk.remove(*id);
                }
            }
        }
        r
    }

    /// After a failed write: closes the database and opens it again (redb
    /// recovers its last commit), so that writing resumes once the disk
    /// allows it. Call with `on_disk` locked (no write in flight). If opening
    /// fails (the disk still refuses), the database stays closed and the next
    /// write tries again.
    fn reopen_after_failure(&self) -> Result<(), StoreError> {
        use std::sync::atomic::Ordering::{AcqRel, Release};
        if !self.reopen.swap(false, AcqRel) {
            return Ok(());
        }
        let mut db = self.db.write();
        // The file lock is released only when the old handle is dropped.
        *db = None;
        match open_db(&self.path) {
            Ok(d) => {
                *db = Some(d);
                Ok(())
            }
            Err(e) => {
                self.reopen.store(true, Release);
                Err(e)
            }
        }
    }

    fn write_txn<'a>(
        &self,
        snapshots: &'a [StreamSnapshot],
        deleted: &'a [String],
        on_disk: &HashMap<String, OnDisk>,
        after: &mut HashMap<&'a str, Option<OnDisk>>,
    ) -> Result<WriteReport, StoreError> {
        let start = Instant::now();
        let db = self.db.read();
        let mut txn = db
            .as_ref()
            .ok_or_else(closed)?
            .begin_write()
            .map_err(db_err)?;
        txn.set_durability(Durability::Immediate).map_err(db_err)?;
        let mut bytes = 0u64;
        {
            let mut table = txn.open_table(STREAMS).map_err(db_err)?;
            let mut history = txn.open_table(HISTORY).map_err(db_err)?;
            for id in deleted {
                table.remove(id.as_str()).map_err(db_err)?;
                delete_rows(&mut history, id, None)?;
                after.insert(id.as_str(), None);
            }
            let mut buf = Vec::new();
            for s in snapshots {
                let id = s.id.as_str();
                // Unknown (never loaded or written by this store, or
                // forgotten after a failed write): written in full.
                let known = match after.get(id) {
                    Some(d) => *d,
                    None => on_disk.get(id).copied(),
                };
                let append_from = match plan(known.as_ref(), s) {
                    Plan::Full => {
                        // Nothing to delete after this write's own delete.
                        if !(after.contains_key(id) && known.is_none()) {
                            delete_rows(&mut history, id, None)?;
                        }
                        0
                    }
                    Plan::Incremental {
                        delete_before,
                        append_from,
                    } => {
                        if delete_before.is_some() {
                            delete_rows(&mut history, id, delete_before)?;
                        }
                        append_from
                    }
                };
                for e in &s.history[append_from..] {
                    let row = codec::encode_row(id, e);
                    history
                        .insert((id, e.t_ns), row.as_slice())
                        .map_err(db_err)?;
                    bytes += row.len() as u64;
                }
                codec::encode_into(s, &mut buf);
                bytes += buf.len() as u64;
                table.insert(id, buf.as_slice()).map_err(db_err)?;
                after.insert(id, Some(OnDisk::of(s)));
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
