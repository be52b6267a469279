//! orient-store: orientd's persistence adapter — stream snapshots in one redb
//! database, written by a periodic [`Flusher`] (`--durability snapshot`) or a
//! [`GroupCommitter`] (`--durability sync`), and loaded back at start-up.
//!
//! Key design decision: the unit of persistence is the engine's whole
//! [`StreamSnapshot`](orient_engine::StreamSnapshot) (config, propagator state, counters, history), one
//! record per stream, replaced in place; and every write is one redb
//! transaction committed with [`redb::Durability::Immediate`]. redb gives
//! atomicity and crash recovery (copy-on-write B-trees, checksummed commit
//! slots), so this crate has no file format, journal or recovery code of its
//! own — only the value encoding.
//!
//! # Layout
//! The database is `DATA_DIR/orientd.redb` ([`DB_FILE`]), with two tables:
//! - `streams`: key `&str` = the stream id, value `&[u8]` = the snapshot in the
//!   encoding of [`codec`] (version [`codec::FORMAT_VERSION`]);
//! - `meta`: key `&str`, value `u64`; `"layout"` = [`LAYOUT_VERSION`] (the set
//!   and meaning of the tables). A database with another layout is refused
//!   at open ([`StoreError::UnsupportedLayout`]).
//!
//! The value encoding is written here, explicitly: a `u16` version, the fields
//! in a fixed order, little-endian, floats as their IEEE bits, and a CRC-32
//! trailer (the table is in [`codec`]). Why not bincode/postcard: they need
//! serde impls, and the engine's and core's types must not derive serde (so it
//! would take a mirror of every type anyway), and their byte layout is then
//! defined by derive order and crate versions rather than by one readable
//! table. The hand-written encoder is ~100 lines, round-trips bit for bit
//! (a restored stream continues exactly as the original), and its decoder
//! validates everything — a damaged or newer record is an error, never a
//! panic or a stream the engine cannot hold. The CRC catches a damaged value
//! that redb's page checksums would not (a value written wrongly, or bytes
//! changed behind redb's back).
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
//! - [`Store::write`]: the primitive both use; deletes first, then snapshots.
//!
//! Each write rewrites the whole record of a changed stream, history
//! included (64 bytes per kept sample): the cost of a flush is proportional to
//! the changed streams' history, not to the samples since the last flush.
//!
//! # Crash guarantees
//! - A write is atomic and durable: when [`Store::write`] returns `Ok`, all of
//!   it is on disk; after a crash (kill -9, power loss with honest fsync)
//!   the store holds exactly the state of the last committed write — never a
//!   torn record, never some streams of a write without the others.
//! - Every record is a state the stream really had (taken under its lock).
//! - `snapshot` mode: a restart sees each stream as of the last successful
//!   flush, so no older than the flush interval (plus one commit's time).
//! - `sync` mode: every [`GroupCommitter::commit`] that returned `Ok` is
//!   reflected after a crash.
//! - A failed write loses nothing: its streams are marked dirty again and its
//!   deletes retried by the next flush.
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
