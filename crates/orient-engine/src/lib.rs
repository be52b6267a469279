//! orient-engine: orientd's streams — registry, validation, atomic batches,
//! history, counters — as a synchronous library with no I/O.
//!
//! Key design decision: the engine is sans-IO and never awaits, sleeps or reads
//! a clock. Transports (HTTP, shared memory) and persistence are adapters that
//! call [`Engine`] methods and receive updates through the synchronous
//! [`Sink`] trait. Each stream sits behind its own mutex inside a sharded
//! registry, so ingest into different streams never contends on one lock, and a
//! reader holds a stream's lock only to copy a few hundred bytes out.
//!
//! A batch is validated completely before any of it is applied, and applying a
//! validated batch cannot fail: a rejected batch leaves the stream's state
//! exactly as it was (only its rejection counters move).

mod config;
mod engine;
mod error;
mod history;
mod id;
mod sink;
mod stream;

pub use config::{
    Body, MAX_GYRO_BIAS, MAX_HISTORY_S, MAX_RATE_LIMIT, RawBody, RawStreamConfig, StreamConfig,
};
pub use engine::{Engine, EngineConfig, HISTORY_PAGE_LIMIT, IdsPage, PutOutcome};
pub use error::{
    ConfigError, CreateError, HistoryError, IngestError, NotFound, PatchError, RejectReason,
    UNKNOWN_STREAM,
};
pub use history::{HISTORY_ENTRY_BYTES, HistoryEntry};
pub use id::{StreamId, is_id_char, shm_key_for};
pub use orient_core::{
    EstimateView, EstimatorKind, EstimatorState, GyroFrame, Integrator, RateSample,
};
pub use sink::{Batch, Sink, Update};
pub use stream::{
    AttitudeView, Counters, ForcesView, HistoryPage, IngestOk, Sample, StreamSnapshot, StreamView,
};
