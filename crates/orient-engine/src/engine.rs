//! The registry of streams: sharded maps of per-stream mutexes, the
//! shared-memory key index, dirty tracking for persistence, and sinks.

use crate::config::{RawBody, RawStreamConfig, StreamConfig};
use crate::error::{CreateError, HistoryError, IngestError, NotFound, RejectReason};
use crate::history::{HISTORY_ENTRY_BYTES, History, HistoryBudget};
use crate::id::{StreamId, shm_key_for};
use crate::sink::{Batch, Sink, Update};
use crate::stream::{
    AttitudeView, HistoryPage, IngestOk, Sample, Stream, StreamSnapshot, StreamView,
};
use parking_lot::{Mutex, RwLock};
use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The most entries one history listing answers (the contract's 100,000).
pub const HISTORY_PAGE_LIMIT: usize = 100_000;

/// Engine-wide limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EngineConfig {
    /// Most streams held at once (memory bound; see ARCHITECTURE.md).
    pub max_streams: usize,
    /// Most samples in one batch (the contract's 100,000).
    pub max_batch: usize,
    /// Number of registry shards (rounded up to a power of two).
    pub shards: usize,
    /// The global budget for kept history, bytes ([`HISTORY_ENTRY_BYTES`]
    /// an entry; `usize::MAX`: none). A create that would take it past the
    /// budget is refused ([`CreateError::HistoryBudget`]); a stream whose
    /// ring the budget cannot grow drops its own oldest entries.
    pub max_history_bytes: usize,
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            max_streams: 1_000_000,
            max_batch: 100_000,
            shards: 64,
            max_history_bytes: usize::MAX,
        }
    }
}

/// A stream in the registry: its state behind a mutex, plus a dirty flag that
/// persistence swaps without taking the lock.
struct Cell {
    /// Set on every change; cleared by [`Engine::take_dirty`].
    dirty: AtomicBool,
    /// Set (under the stream's lock) when the stream is deleted: a writer that
    /// found the cell just before must not apply to it.
    removed: AtomicBool,
    stream: Mutex<Stream>,
}

type Shard = RwLock<HashMap<Arc<str>, Arc<Cell>>>;

/// A page of stream ids ([`Engine::ids_page`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct IdsPage {
    /// Streams in the engine.
    pub total: usize,
    /// Of them, those the filter accepted.
    pub matched: usize,
    /// The page's ids, sorted.
    pub ids: Vec<Arc<str>>,
}

/// Whether a create replaced an existing stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PutOutcome {
    /// A new stream.
    Created,
    /// An existing stream was reset to the new configuration.
    Replaced,
}

/// The stream registry. Cheap to share (`Arc<Engine>`); every method takes
/// `&self` and is safe to call from any thread.
pub struct Engine {
    config: EngineConfig,
    shards: Box<[Shard]>,
    mask: usize,
    /// shm_key → stream; written on create/delete, read by shared-memory ingest.
    by_key: RwLock<HashMap<u64, Arc<Cell>>>,
    /// Ids deleted since the last [`Engine::take_deleted`] (for persistence).
    deleted: Mutex<Vec<String>>,
    sinks: Vec<Arc<dyn Sink>>,
    /// Every stream's id, sorted (its size is the stream count); the lock
    /// serialises create/delete so the count and key index stay exact.
    admin: Mutex<BTreeSet<Arc<str>>>,
    /// The next [`StreamSnapshot::epoch`]: taken on every create and replace,
    /// raised above every restored stream's epoch.
    next_epoch: AtomicU64,
    /// Numbers every change notified to the sinks (taken under the stream's
    /// lock, so one stream's numbers grow in the order its changes happened).
    next_change: AtomicU64,
    /// What every stream's history ring is charged to.
    history_budget: Arc<HistoryBudget>,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("config", &self.config)
            .field("streams", &self.len())
            .finish_non_exhaustive()
    }
}

fn shard_hash(id: &str) -> usize {
    // FNV-1a again: cheap, and ids are short.
    shm_key_for(id, 0) as usize
}

impl Engine {
    /// An empty engine with `sinks` receiving every update.
    #[must_use]
    pub fn new(config: EngineConfig, sinks: Vec<Arc<dyn Sink>>) -> Self {
        let n = config.shards.max(1).next_power_of_two();
        Self {
            config,
            shards: (0..n).map(|_| RwLock::new(HashMap::new())).collect(),
            mask: n - 1,
            by_key: RwLock::new(HashMap::new()),
            deleted: Mutex::new(Vec::new()),
            sinks,
            admin: Mutex::new(BTreeSet::new()),
            next_epoch: AtomicU64::new(1),
            next_change: AtomicU64::new(1),
            history_budget: Arc::new(HistoryBudget::new(
                config.max_history_bytes / HISTORY_ENTRY_BYTES,
            )),
        }
    }

    /// Bytes of history all streams' rings are charged for now (their
    /// allocated capacity, [`HISTORY_ENTRY_BYTES`] an entry).
    #[must_use]
    pub fn history_bytes(&self) -> usize {
        self.history_budget
            .used()
            .saturating_mul(HISTORY_ENTRY_BYTES)
    }

    /// The history budget in bytes (a whole number of entries).
    #[must_use]
    pub fn history_budget_bytes(&self) -> usize {
        self.history_budget
            .limit()
            .saturating_mul(HISTORY_ENTRY_BYTES)
    }

    /// A fresh epoch, never handed out before by this engine nor held by a
    /// stream restored into it.
    fn new_epoch(&self) -> u64 {
        self.next_epoch.fetch_add(1, Ordering::Relaxed)
    }

    /// The engine's limits.
    #[must_use]
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }

    fn shard(&self, id: &str) -> &Shard {
        &self.shards[shard_hash(id) & self.mask]
    }

    fn cell(&self, id: &str) -> Result<Arc<Cell>, NotFound> {
        self.shard(id)
            .read()
            .get(id)
            .cloned()
            .ok_or_else(|| NotFound(id.to_string()))
    }

    /// Number of streams.
    #[must_use]
    pub fn len(&self) -> usize {
        self.admin.lock().len()
    }

    /// Whether there are no streams.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Creates the stream `id`, or replaces (resets) it if it exists. Its
    /// shm_key is kept on replace.
    pub fn put(
        &self,
        id: &StreamId,
        raw: &RawStreamConfig,
    ) -> Result<(StreamView, PutOutcome), CreateError> {
        let config = StreamConfig::validate(raw)?;
        let mut registry = self.admin.lock();
        if let Ok(cell) = self.cell(id.as_str()) {
            let mut s = cell.stream.lock();
            let key = s.shm_key;
            let history = s.history.take_fresh();
            *s = Stream::new(id.arc().clone(), key, self.new_epoch(), config, history);
            cell.dirty.store(true, Ordering::Release);
            let view = s.view();
            let u = self.update_of(id.as_str(), &s);
            drop(s);
            drop(registry);
            self.notify(&u);
            return Ok((view, PutOutcome::Replaced));
        }
        if registry.len() >= self.config.max_streams {
            return Err(CreateError::TooManyStreams {
                max: self.config.max_streams,
            });
        }
        let key = shm_key_for(id.as_str(), 0);
        let taken = self.by_key.read().get(&key).cloned();
        if let Some(other) = taken {
            return Err(CreateError::KeyTaken {
                key,
                other: other.stream.lock().id.to_string(),
            });
        }
        // The new stream's first history entry (so its newest sample can
        // always be queried): refused when the budget has no room for it.
        if !self.history_budget.take_exact(1) {
            return Err(CreateError::HistoryBudget {
                budget_bytes: self.history_budget_bytes(),
                used_bytes: self.history_bytes(),
            });
        }
        let history = History::new(self.history_budget.clone(), 1);
        let stream = Stream::new(id.arc().clone(), key, self.new_epoch(), config, history);
        let view = stream.view();
        self.insert(stream, &mut registry);
        drop(registry);
        for sink in &self.sinks {
            sink.on_created(id.as_str(), key);
        }
        Ok((view, PutOutcome::Created))
    }

    fn insert(&self, stream: Stream, ids: &mut BTreeSet<Arc<str>>) {
        let id = stream.id.clone();
        let key = stream.shm_key;
        let cell = Arc::new(Cell {
            dirty: AtomicBool::new(true),
            removed: AtomicBool::new(false),
            stream: Mutex::new(stream),
        });
        self.by_key.write().insert(key, cell.clone());
        if self.shard(&id).write().insert(id.clone(), cell).is_none() {
            ids.insert(id);
        }
    }

    /// Restores a stream from a snapshot (replacing one of the same id). Used at
    /// start-up by persistence; the restored stream is not marked dirty. It keeps
    /// its epoch, and every epoch handed out later is larger.
    pub fn restore(&self, snap: StreamSnapshot) {
        let mut registry = self.admin.lock();
        self.next_epoch
            .fetch_max(snap.epoch.saturating_add(1), Ordering::Relaxed);
        let stream = Stream::restore(snap, self.history_budget.clone());
        if let Ok(old) = self.cell(&stream.id) {
            self.by_key.write().remove(&old.stream.lock().shm_key);
        }
        let id = stream.id.clone();
        self.insert(stream, &mut registry);
        if let Ok(cell) = self.cell(&id) {
            cell.dirty.store(false, Ordering::Release);
        }
    }

    /// Deletes a stream.
    pub fn delete(&self, id: &str) -> Result<(), NotFound> {
        let mut registry = self.admin.lock();
        let cell = self
            .shard(id)
            .write()
            .remove(id)
            .ok_or_else(|| NotFound(id.to_string()))?;
        registry.remove(id);
        let key = {
            let s = cell.stream.lock();
            // A writer that found the cell before it was removed and waits
            // for its lock must not apply to it (its answer would be a lie).
            cell.removed.store(true, Ordering::Release);
            s.shm_key
        };
        self.by_key.write().remove(&key);
        self.deleted.lock().push(id.to_string());
        drop(registry);
        for sink in &self.sinks {
            sink.on_removed(id, key);
        }
        Ok(())
    }

    /// Changes the body parameters without resetting the attitude.
    pub fn patch_body(
        &self,
        id: &str,
        patch: &RawBody,
    ) -> Result<StreamView, crate::error::PatchError> {
        let cell = self.cell(id)?;
        let mut s = cell.stream.lock();
        if cell.removed.load(Ordering::Acquire) {
            return Err(NotFound(id.to_string()).into());
        }
        s.config.body = s.config.body.patched(patch)?;
        cell.dirty.store(true, Ordering::Release);
        let view = s.view();
        let u = self.update_of(id, &s);
        drop(s);
        self.notify(&u);
        Ok(view)
    }

    /// Applies a batch atomically (see the contract): all of it, or — on any
    /// invalid sample — nothing (only the rejection counter moves).
    pub fn ingest(&self, id: &str, samples: &[Sample]) -> Result<IngestOk, IngestError> {
        self.ingest_encoded(id, samples, None)
    }

    /// As [`Engine::ingest`], for a batch decoded from `encoded`, its
    /// protobuf `SampleBatch` as received: the sinks get those bytes with the
    /// samples ([`Batch::encoded`]). Only pass bytes that decode to exactly
    /// `samples`.
    pub fn ingest_encoded(
        &self,
        id: &str,
        samples: &[Sample],
        encoded: Option<&[u8]>,
    ) -> Result<IngestOk, IngestError> {
        let cell = self.cell(id)?;
        self.ingest_cell(&cell, Batch { samples, encoded })
    }

    /// As [`Engine::ingest`], addressing the stream by its shared-memory key.
    pub fn ingest_by_key(&self, shm_key: u64, samples: &[Sample]) -> Result<IngestOk, IngestError> {
        let cell = self.cell_by_key(shm_key)?;
        self.ingest_cell(&cell, Batch::of(samples))
    }

    fn cell_by_key(&self, shm_key: u64) -> Result<Arc<Cell>, NotFound> {
        self.by_key
            .read()
            .get(&shm_key)
            .cloned()
            .ok_or_else(|| NotFound(format!("shm_key {shm_key}")))
    }

    /// Counts a batch of `samples` samples that a transport rejected before
    /// it could be read as [`Sample`]s (a malformed shared-memory sample) on
    /// the stream of `shm_key`, as [`Engine::ingest`] counts its own
    /// rejections (every sample, at least 1); nothing else changes.
    pub fn count_rejected_by_key(
        &self,
        shm_key: u64,
        reason: RejectReason,
        samples: usize,
    ) -> Result<(), NotFound> {
        let cell = self.cell_by_key(shm_key)?;
        let mut s = cell.stream.lock();
        if cell.removed.load(Ordering::Acquire) {
            return Err(NotFound(s.id.to_string()));
        }
        s.counters.rejected[reason.index()] += samples.max(1) as u64;
        Ok(())
    }

    fn ingest_cell(&self, cell: &Cell, batch: Batch<'_>) -> Result<IngestOk, IngestError> {
        let samples = batch.samples;
        let mut s = cell.stream.lock();
        if cell.removed.load(Ordering::Acquire) {
            // Deleted between the lookup and the lock: as if never found.
            return Err(NotFound(s.id.to_string()).into());
        }
        let ok = s.ingest(samples, self.config.max_batch)?;
        cell.dirty.store(true, Ordering::Release);
        if self.sinks.is_empty() || samples.is_empty() {
            return Ok(ok);
        }
        let id = s.id.clone();
        let u = self.update_of(&id, &s);
        // The batch itself while the lock is held: one stream's batches
        // reach a recording sink in the order they were applied, even from
        // two ingesting threads (see `Sink::on_samples`).
        for sink in &self.sinks {
            sink.on_samples(&u, &batch);
        }
        drop(s);
        self.notify(&u);
        Ok(ok)
    }

    /// The next change number (call with the stream's lock held).
    fn change(&self) -> u64 {
        self.next_change.fetch_add(1, Ordering::Relaxed)
    }

    /// The update a stream's change tells the sinks (call with the
    /// stream's lock held: it takes the next change number).
    fn update_of<'a>(&self, id: &'a str, s: &Stream) -> Update<'a> {
        Update {
            id,
            shm_key: s.shm_key,
            change: self.change(),
            epoch: s.epoch,
            config: s.config,
            view: s.attitude(),
        }
    }

    /// Tells the sinks, after the stream's lock is released (so a slow sink
    /// never holds a stream up); `u.change` orders one stream's changes,
    /// `u.epoch` names its incarnation.
    fn notify(&self, u: &Update<'_>) {
        for sink in &self.sinks {
            sink.on_update(u);
        }
    }

    /// The stream's description.
    pub fn view(&self, id: &str) -> Result<StreamView, NotFound> {
        Ok(self.cell(id)?.stream.lock().view())
    }

    /// The id of the stream with this shared-memory key.
    #[must_use]
    pub fn id_for_key(&self, shm_key: u64) -> Option<Arc<str>> {
        self.by_key
            .read()
            .get(&shm_key)
            .map(|c| c.stream.lock().id.clone())
    }

    /// Every stream's description, sorted by id.
    #[must_use]
    pub fn list(&self) -> Vec<StreamView> {
        let mut v: Vec<StreamView> = self
            .shards
            .iter()
            .flat_map(|sh| {
                let cells: Vec<Arc<Cell>> = sh.read().values().cloned().collect();
                cells.into_iter().map(|c| c.stream.lock().view())
            })
            .collect();
        v.sort_by(|a, b| a.id.cmp(&b.id));
        v
    }

    /// Every stream's id, sorted: a pointer copy per stream, no stream lock
    /// and no sort (the engine keeps them in order).
    #[must_use]
    pub fn ids(&self) -> Vec<Arc<str>> {
        self.admin.lock().iter().cloned().collect()
    }

    /// One page of the sorted ids that `keep` accepts: the `offset`-th to
    /// the `offset + limit`-th of them, with how many there are in all and
    /// how many `keep` accepted. Copies only the page's ids (it scans the
    /// rest under the registry lock, which only create and delete take).
    pub fn ids_page(&self, keep: impl Fn(&str) -> bool, offset: usize, limit: usize) -> IdsPage {
        let ids = self.admin.lock();
        let mut page = IdsPage {
            total: ids.len(),
            ..IdsPage::default()
        };
        for id in ids.iter().filter(|id| keep(id)) {
            if page.matched >= offset && page.ids.len() < limit {
                page.ids.push(id.clone());
            }
            page.matched += 1;
        }
        page
    }

    /// The current attitude.
    pub fn attitude(&self, id: &str) -> Result<AttitudeView, NotFound> {
        Ok(self.cell(id)?.stream.lock().attitude())
    }

    /// The attitude at a past time `t_ns`, from the kept history.
    pub fn attitude_at(&self, id: &str, t_ns: u64) -> Result<AttitudeView, HistoryError> {
        self.cell(id)?.stream.lock().attitude_at(t_ns)
    }

    /// The kept history between `from_t_ns` and `to_t_ns` (inclusive), oldest
    /// first, at most `limit` entries (the contract's listing uses
    /// [`HISTORY_PAGE_LIMIT`]); see [`HistoryPage::next_t_ns`] to continue.
    pub fn history(
        &self,
        id: &str,
        from_t_ns: u64,
        to_t_ns: u64,
        limit: usize,
    ) -> Result<HistoryPage, HistoryError> {
        self.cell(id)?
            .stream
            .lock()
            .history(from_t_ns, to_t_ns, limit)
    }

    /// A snapshot of one stream (consistent: taken under its lock).
    pub fn snapshot(&self, id: &str) -> Result<StreamSnapshot, NotFound> {
        Ok(self.cell(id)?.stream.lock().snapshot())
    }

    /// Snapshots of every stream changed since the last call, clearing their
    /// dirty flags. A stream changed while this runs is either included or stays
    /// dirty for the next call; nothing is lost.
    #[must_use]
    pub fn take_dirty(&self) -> Vec<StreamSnapshot> {
        let mut out = Vec::new();
        for sh in self.shards.iter() {
            let cells: Vec<Arc<Cell>> = sh
                .read()
                .values()
                .filter(|c| c.dirty.load(Ordering::Acquire))
                .cloned()
                .collect();
            for c in cells {
                let s = c.stream.lock();
                // Cleared under the lock: a later change sets it again after us.
                c.dirty.store(false, Ordering::Release);
                out.push(s.snapshot());
            }
        }
        out
    }

    /// Marks a stream dirty again (persistence failed to write it).
    pub fn mark_dirty(&self, id: &str) {
        if let Ok(c) = self.cell(id) {
            c.dirty.store(true, Ordering::Release);
        }
    }

    /// Ids deleted since the last call.
    #[must_use]
    pub fn take_deleted(&self) -> Vec<String> {
        std::mem::take(&mut *self.deleted.lock())
    }
}
