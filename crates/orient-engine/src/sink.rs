//! The synchronous output trait through which transports learn of updates.

use crate::config::StreamConfig;
use crate::stream::{AttitudeView, Sample};

/// One stream's state right after an accepted batch, a body patch, or a
/// replace (which resets it: `view.t_ns` is then `None`).
#[derive(Debug, Clone, Copy)]
pub struct Update<'a> {
    /// Stream id.
    pub id: &'a str,
    /// Its shared-memory key.
    pub shm_key: u64,
    /// Change number, engine-wide, ≥ 1: a stream's changes have increasing
    /// numbers in the order they happened. Sinks are called after the
    /// stream's lock is released, so two threads changing one stream may
    /// reach a sink in the other order: a sink that keeps "the latest" per
    /// stream keeps the highest number.
    pub change: u64,
    /// The stream's incarnation (see [`crate::StreamSnapshot::epoch`]): a new
    /// value on every create and every replace, so a sink that missed the
    /// replace notice still tells a replaced stream's batches from the old
    /// one's.
    pub epoch: u64,
    /// The stream's configuration (with its current body).
    pub config: StreamConfig,
    /// The stream's current attitude, exactly what a reader would get.
    pub view: AttitudeView,
}

/// An accepted batch, as [`Sink::on_samples`] sees it.
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    /// The samples as applied.
    pub samples: &'a [Sample],
    /// The batch's protobuf encoding (an `orientd.v1.SampleBatch`) exactly
    /// as the transport received it, when it arrived as one: the bytes the
    /// samples were decoded from, so they decode to exactly `samples` (and
    /// may carry fields this version does not know). A sink that keeps the
    /// batch can keep these bytes instead of encoding the samples again.
    pub encoded: Option<&'a [u8]>,
}

impl<'a> Batch<'a> {
    /// A batch of samples that came without an encoding of its own.
    #[must_use]
    pub fn of(samples: &'a [Sample]) -> Self {
        Self {
            samples,
            encoded: None,
        }
    }
}

/// Receives updates from the engine. Called synchronously on the ingesting
/// thread after the stream's lock is released (except
/// [`Sink::on_samples`]), once per accepted batch, so an
/// implementation must be quick and must not block: hand the update to a
/// channel, a `watch`, or a lock-free slot, and return. It must not call back
/// into the engine's write methods.
pub trait Sink: Send + Sync {
    /// A stream changed.
    fn on_update(&self, update: &Update<'_>);
    /// A stream was deleted.
    fn on_removed(&self, _id: &str, _shm_key: u64) {}
    /// A stream was created (not replaced: a replace is an [`Sink::on_update`]
    /// with `t_ns` `None`). It has no sample yet. Called after the registry's
    /// lock is released.
    fn on_created(&self, _id: &str, _shm_key: u64) {}
    /// A batch was accepted, with the samples as applied (recording keeps
    /// them). Unlike the other calls, this one is made while the stream's
    /// lock is still held, just before [`Sink::on_update`] for the same
    /// batch: one stream's batches arrive in the order they were applied,
    /// whichever threads ingest them, and before that stream's
    /// [`Sink::on_removed`]. So it must be quicker still (a copy into a
    /// queue). The default does nothing, so a sink that does not record
    /// costs one empty call per batch.
    fn on_samples(&self, _update: &Update<'_>, _batch: &Batch<'_>) {}
}
