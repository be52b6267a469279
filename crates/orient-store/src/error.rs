//! [`StoreError`]: everything a store operation can fail with.

use crate::codec::DecodeError;
use std::path::PathBuf;
use std::sync::Arc;

/// A store operation failed. Which variants an operation returns is in its
/// docs; every variant says what to tell an operator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    /// [`crate::Store::open`]: the data directory could not be created.
    #[error("cannot create the data directory {}: {source}", dir.display())]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// [`crate::Store::open`]: redb could not open or create the database
    /// (already open in another process, not a redb file, or unreadable).
    #[error("cannot open the database {}: {source}", path.display())]
    Open {
        /// The database file.
        path: PathBuf,
        /// Why.
        source: redb::DatabaseError,
    },
    /// [`crate::Store::open`]: the database was written by a build with
    /// another table layout: a newer one, or an older one (this build does not
    /// migrate them; layout 1 kept the history inside each stream's record).
    #[error(
        "database layout version {found} is not supported (this build reads and writes only \
         version {supported}; older layouts are not migrated: move the data directory aside \
         or delete it)"
    )]
    UnsupportedLayout {
        /// The layout version stored in the database.
        found: u64,
        /// [`crate::LAYOUT_VERSION`].
        supported: u64,
    },
    /// A transaction, table or commit failed inside redb (I/O error, disk
    /// full, damaged file).
    #[error("database error: {0}")]
    Database(#[from] redb::Error),
    /// Loading: the record under `id` cannot be decoded (damaged, or written
    /// by a newer build).
    #[error("stored stream {id:?} is unreadable: {source}")]
    Corrupt {
        /// The record's key.
        id: String,
        /// Why it cannot be decoded.
        source: DecodeError,
    },
    /// [`crate::Store::write`]: a snapshot's id is not a valid stream id, so
    /// it could never be loaded again; nothing was written.
    #[error("refusing to write stream {id:?}: {reason}")]
    InvalidSnapshot {
        /// The offending id.
        id: String,
        /// Why it is invalid.
        reason: String,
    },
    /// [`crate::GroupCommitter`]: the committer has stopped (shut down, or its
    /// thread died), so the request was not committed.
    #[error("the group committer has stopped")]
    Stopped,
    /// [`crate::GroupCommitter`]: the round's write failed; every request of
    /// that round gets the same (shared) error.
    #[error("group commit failed: {0}")]
    Group(Arc<StoreError>),
    /// A bug: code inside the store panicked during `during`; the request was
    /// not committed.
    #[error("internal error: a panic during {during}")]
    Panicked {
        /// What was running.
        during: &'static str,
    },
    /// [`crate::GroupCommitter`]: its thread could not be started.
    #[error("cannot start the group-commit thread: {0}")]
    Spawn(std::io::Error),
}

impl StoreError {
    /// The error behind a shared [`StoreError::Group`] wrapper (or `self`).
    #[must_use]
    pub fn root(&self) -> &StoreError {
        match self {
            StoreError::Group(inner) => inner.root(),
            other => other,
        }
    }
}

/// Converts any redb error into [`StoreError::Database`].
pub(crate) fn db(e: impl Into<redb::Error>) -> StoreError {
    StoreError::Database(e.into())
}
