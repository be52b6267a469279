//! orient-store: orientd's persistence adapter — stream snapshots in one redb
//! database, written by a periodic [`Flusher`] (`--durability snapshot`) or a
//! [`GroupCommitter`] (`--durability sync`), and loaded back at start-up.
//!
//! Key design decision: the unit of persistence is the engine's
//! [`StreamSnapshot`](orient_engine::StreamSnapshot), split in two: a small
//! state record per stream (config, propagator state, counters, shm_key,
//! epoch and the kept history range), replaced in place, and one row per
//! history entry, appended and trimmed — so a write costs what changed, not
//! the length of the history. Every write is one redb transaction committed
//! with [`redb::Durability::Immediate`]. redb gives atomicity and crash
//! recovery (copy-on-write B-trees, checksummed commit slots), so this crate
//! has no file format, journal or recovery code of its own — only the value
//! encodings.
//!
//! # Layout
//! The database is `DATA_DIR/orientd.redb` ([`DB_FILE`]), with three tables
//! (layout [`LAYOUT_VERSION`] = 2):
//! - `streams`: key `&str` = the stream id, value `&[u8]` = its state record
//!   in the encoding of [`codec`] (version [`codec::FORMAT_VERSION`]), which
//!   ends with the kept history's count, oldest and newest `t_ns`;
//! - `history`: key `(&str, u64)` = (stream id, sample `t_ns`), value `&[u8]`
//!   = one history entry ([`codec::HISTORY_ROW_BYTES`] = 60 bytes: attitude,
//!   body rate, CRC over key and value). redb orders tuple keys element by
//!   element, so a stream's rows are one contiguous range, oldest first, and
//!   both tables are sorted by stream id first (loading walks them together);
//! - `meta`: key `&str`, value `u64`; `"layout"` = [`LAYOUT_VERSION`] (the set
//!   and meaning of the tables). A database with another layout is refused
//!   at open ([`StoreError::UnsupportedLayout`]); in particular layout 1
//!   (the whole history inside each record) is not migrated — there were no
//!   deployments of it.
//!
//! The value encodings are written here, explicitly: a `u16` version (state
//! records), the fields in a fixed order, little-endian, floats as their IEEE
//! bits, and a CRC-32 trailer (the tables are in [`codec`]). Why not
//! bincode/postcard: they need serde impls, and the engine's and core's types
//! must not derive serde (so it would take a mirror of every type anyway), and
//! their byte layout is then defined by derive order and crate versions rather
//! than by one readable table. The hand-written encoder round-trips bit for
//! bit (a restored stream continues exactly as the original), and its decoder
//! validates everything — a damaged or newer record or row, rows that are not
//! exactly the record's kept range, or rows without a record, are errors,
//! never a panic or a stream the engine cannot hold. The CRC catches a
//! damaged value that redb's page checksums would not (a value written
//! wrongly, bytes changed behind redb's back, a row under another key).
//!
//! # What is written when
//! - [`Flusher::flush`] (every `--snapshot-interval-ms` in `snapshot` mode,
//!   and at clean shutdown in both persistent modes): the ids deleted since
//!   the last flush, then a snapshot of every stream changed since the last
//!   flush ([`orient_engine::Engine::take_dirty`]), in one transaction. Nothing
//!   changed: no transaction.
//! - [`GroupCommitter::commit`] (after each accepted batch in `sync` mode): the
//!   same drain-and-write, shared by every request that queued while the
//!   previous round was writing; the caller is answered after the fsync.
//! - [`Store::write`]: the primitive both use; deletes first (record and all
//!   history rows), then snapshots. Per snapshot, its state record (~350
//!   bytes) is rewritten, and its history is written incrementally when it
//!   continues what is on disk: the entries newer than the newest row on disk
//!   are inserted and the rows older than the snapshot's oldest entry (those
//!   that left the kept window) deleted. "Continues" means: the store knows
//!   what is on disk for the id (it loaded or wrote it; kept in memory per id —
//!   epoch, oldest time, newest row — and updated only after a successful
//!   commit), the epoch is the same ([`orient_engine::StreamSnapshot::epoch`]
//!   changes on every create and replace, whose times restart), the kept
//!   window starts no earlier than the rows on disk, and the newest row on
//!   disk is one of the snapshot's entries, bit for bit. Otherwise — a new or
//!   replaced stream, a stream this store has not loaded, one whose write
//!   failed, another engine's stream under the same id — all of its rows are
//!   deleted and all of its entries written. A stream of 10,000 entries that
//!   took 10 samples since the last write costs its record + 10 × 60 bytes
//!   (layout 1 rewrote all of it: ~640 KB).
//!
//! What stays proportional to the history: the engine's `take_dirty` copies
//! each dirty stream's whole history into its snapshot (memory, under the
//! stream's lock), and a load reads every row.
//!
//! # Crash guarantees
//! - A write is atomic and durable: when [`Store::write`] returns `Ok`, all of
//!   it is on disk; after a crash (kill -9, power loss with honest fsync)
//!   the store holds exactly the state of the last committed write — never a
//!   torn record, never some streams of a write without the others.
//! - Every stream on disk is a state the stream really had (taken under its
//!   lock), history included: its record and its rows are written in the
//!   same transaction, so the rows are exactly the kept range the record
//!   names, and the newest is the propagator's last sample (checked on load).
//! - `snapshot` mode: a restart sees each stream as of the last successful
//!   flush, so no older than the flush interval (plus one commit's time).
//! - `sync` mode: every [`GroupCommitter::commit`] that returned `Ok` is
//!   reflected after a crash.
//! - A failed write loses nothing: its streams are marked dirty again and its
//!   deletes retried by the next flush; the store forgets what it knew of
//!   their rows (a failed commit may or may not have reached the disk), so
//!   the retry writes those streams in full.
//! - Drain-and-write cycles on one [`Store`] are serialised; the engine must
//!   be drained only through this crate (see [`GroupCommitter`] for why).
//! - Commits use redb's default one-phase commit (one fsync; the newest commit
//!   slot with a valid checksum wins on recovery) without quick-repair, to keep
//!   the `sync` mode's latency at one fsync. The price: the first open after a
//!   crash walks and verifies the whole file, which takes longer as it grows.
//!
//! # Threads
//! Everything here is synchronous and blocks on disk I/O; no async runtime is
//! involved. [`Store`], [`Flusher`] and [`GroupCommitter`] are `Send + Sync`;
//! call them from a dedicated thread or `spawn_blocking`. An async caller of
//! group commit uses [`GroupCommitter::commit_with`] and a oneshot channel.

pub mod codec;
mod error;
mod flush;
mod group;
mod store;

pub use codec::DecodeError;
pub use error::StoreError;
pub use flush::Flusher;
pub use group::{CommitCallback, GroupCommitter, RoundObserver, RoundReport};
pub use store::{DB_FILE, FlushReport, LAYOUT_VERSION, Loaded, Store, WriteReport};

// The daemon shares these across threads.
const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    send_sync::<Store>();
    send_sync::<Flusher>();
    send_sync::<GroupCommitter>();
};
