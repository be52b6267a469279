//! One stream: configuration, estimator, history and counters, with the
//! contract's batch semantics (validate everything, then apply).

use crate::config::{Body, StreamConfig};
use crate::error::{HistoryError, IngestError, RejectReason};
use crate::history::{History, HistoryBudget, HistoryEntry};
use orient_core::quat::{Quat, Vec3};
use orient_core::rotation::rotate;
use orient_core::{
    EstimateView, Estimator, EstimatorKind, EstimatorState, Forces, ImuSample, StepOutcome,
    fictitious_forces,
};
use std::sync::Arc;

/// One sample: time (ns, strictly increasing per stream), gyro rate (rad/s,
/// in the stream's `gyro_frame`) and, optionally, the accelerometer (m/s²)
/// and magnetometer (any unit) readings taken with it (body frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// ns, any epoch.
    pub t_ns: u64,
    /// rad/s `[x, y, z]`.
    pub gyro: [f64; 3],
    /// m/s² `[x, y, z]` (specific force), if the sample carries one.
    pub acc: Option<[f64; 3]>,
    /// `[x, y, z]`, any unit (the same for the whole stream), if the sample carries one.
    pub mag: Option<[f64; 3]>,
}

impl Sample {
    /// A gyro-only sample.
    #[must_use]
    pub fn gyro(t_ns: u64, gyro: [f64; 3]) -> Self {
        Self {
            t_ns,
            gyro,
            acc: None,
            mag: None,
        }
    }
}

/// A stream's counters since it was created or last replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Samples accepted (= the attitude document's `samples`).
    pub accepted: u64,
    /// Samples rejected, by [`RejectReason`] (index: `RejectReason::ALL`): every
    /// sample of a rejected batch counts under the batch's reason.
    pub rejected: [u64; RejectReason::ALL.len()],
    /// Intervals longer than `max_gap_s` (attitude held across them).
    pub gaps: u64,
}

impl Counters {
    /// `(reason, count)` pairs, all reasons, in a stable order.
    pub fn rejected_by_reason(&self) -> impl Iterator<Item = (RejectReason, u64)> + '_ {
        RejectReason::ALL
            .iter()
            .map(|&r| (r, self.rejected[r.index()]))
    }
}

/// The outcome of an accepted batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IngestOk {
    /// Samples applied (the whole batch).
    pub accepted: usize,
    /// The newest sample time, `None` for an empty batch on a fresh stream.
    pub t_ns: Option<u64>,
    /// The attitude after the batch.
    pub attitude: Quat,
    /// Gaps found in this batch.
    pub gaps: u64,
}

/// The current (or a past) attitude of a stream, with what a reader needs:
/// the one type every reader and every sink gets (HTTP, WebSocket, shared
/// memory), so each of them only translates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeView {
    /// Newest (or requested) sample time; `None` before the first sample.
    pub t_ns: Option<u64>,
    /// Attitude, body → world, unit norm.
    pub attitude: Quat,
    /// Bias-corrected body rate, body coordinates, rad/s.
    pub body_rate: Vec3,
    /// Derivative of the body rate at the newest sample, rad/s² (zero for past queries
    /// — the history keeps attitude and rate only).
    pub body_angular_acceleration: Vec3,
    /// Samples accepted since create/replace, up to `t_ns`.
    pub samples: u64,
    /// The body parameters (for forces).
    pub body: Body,
    /// Bias, rest, disturbance and covariance at the newest sample; `None`
    /// for a past time (the history keeps attitudes and rates only).
    pub estimate: Option<EstimateView>,
}

/// The fictitious forces on the body's point (contract formulas, see
/// [`orient_core::forces`]) in both frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForcesView {
    /// Body coordinates.
    pub body: Forces,
    /// World coordinates (`R ·` each).
    pub world: Forces,
}

impl AttitudeView {
    /// The fictitious forces of this view, from its bias-corrected rate and
    /// its angular acceleration: computed here once, so that every transport
    /// reports the same numbers.
    #[must_use]
    pub fn forces(&self) -> ForcesView {
        let b = &self.body;
        let body = fictitious_forces(
            b.mass_kg,
            &self.body_rate,
            &self.body_angular_acceleration,
            &b.point_m,
            &b.point_velocity_mps,
        );
        ForcesView {
            body,
            world: body.map(|v| rotate(&self.attitude, v)),
        }
    }
}

/// One answer of a history listing ([`crate::Engine::history`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HistoryPage {
    /// The kept entries in the range asked for, oldest first.
    pub entries: Vec<HistoryEntry>,
    /// When more entries of the range remain: the time of the first of them
    /// (the inclusive lower bound that continues the listing).
    pub next_t_ns: Option<u64>,
}

/// A stream's description: id, config, key, counters.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamView {
    /// The id.
    pub id: Arc<str>,
    /// The shared-memory key (stable for the stream's life and across restarts).
    pub shm_key: u64,
    /// The validated configuration (with the current body).
    pub config: StreamConfig,
    /// Counters since create/replace.
    pub counters: Counters,
    /// The newest sample time.
    pub t_ns: Option<u64>,
}

/// Everything about a stream, as plain data: what persistence writes and
/// [`crate::Engine::restore`] reads back. Restoring a snapshot gives a stream
/// that continues exactly as the original would have.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamSnapshot {
    /// The id.
    pub id: String,
    /// The shared-memory key.
    pub shm_key: u64,
    /// Which incarnation of the id this is: a fresh value from the engine's
    /// counter on every create and every replace (PUT), kept by ingest, patch
    /// and restore. Persistence compares it to tell "the same stream, more
    /// samples" from "a new stream under the same id, whose times restart".
    pub epoch: u64,
    /// Configuration (with the current body).
    pub config: StreamConfig,
    /// The estimator's dynamic state.
    pub estimator: EstimatorState,
    /// Counters.
    pub counters: Counters,
    /// The kept history, oldest first.
    pub history: Vec<HistoryEntry>,
}

#[derive(Debug)]
pub(crate) struct Stream {
    pub id: Arc<str>,
    pub shm_key: u64,
    /// See [`StreamSnapshot::epoch`].
    pub epoch: u64,
    pub config: StreamConfig,
    pub est: Estimator,
    pub counters: Counters,
    pub history: History,
}

impl Stream {
    /// A new stream; `history` is empty, with its budget charge taken.
    pub fn new(
        id: Arc<str>,
        shm_key: u64,
        epoch: u64,
        config: StreamConfig,
        history: History,
    ) -> Self {
        Self {
            id,
            shm_key,
            epoch,
            config,
            est: Estimator::new(config.estimator_config()),
            counters: Counters::default(),
            history,
        }
    }

    pub fn restore(s: StreamSnapshot, budget: Arc<HistoryBudget>) -> Self {
        Self {
            id: Arc::from(s.id.as_str()),
            shm_key: s.shm_key,
            epoch: s.epoch,
            config: s.config,
            est: Estimator::restore(s.config.estimator_config(), &s.estimator),
            counters: s.counters,
            history: History::from_entries(s.history, budget),
        }
    }

    pub fn snapshot(&self) -> StreamSnapshot {
        StreamSnapshot {
            id: self.id.to_string(),
            shm_key: self.shm_key,
            epoch: self.epoch,
            config: self.config,
            estimator: self.est.state(),
            counters: self.counters,
            history: self.history.entries().copied().collect(),
        }
    }

    /// Checks a whole batch against the contract's rules without changing
    /// anything. Samples are checked in order and the first failure is reported
    /// with its index.
    pub fn validate(&self, samples: &[Sample], max_batch: usize) -> Result<(), IngestError> {
        if samples.len() > max_batch {
            return Err(IngestError::TooLarge {
                len: samples.len(),
                max: max_batch,
            });
        }
        let max_rate_sq = self.config.max_rate * self.config.max_rate;
        let mut prev = self.est.last_t_ns();
        for (index, s) in samples.iter().enumerate() {
            if let Some(p) = prev
                && s.t_ns <= p
            {
                return Err(IngestError::OutOfOrder {
                    index,
                    t_ns: s.t_ns,
                    prev_t_ns: p,
                });
            }
            for (field, v) in [
                ("gyro", Some(&s.gyro)),
                ("acc", s.acc.as_ref()),
                ("mag", s.mag.as_ref()),
            ] {
                if let Some(v) = v
                    && !v.iter().all(|x| x.is_finite())
                {
                    return Err(IngestError::NonFinite {
                        index,
                        field,
                        value: *v,
                    });
                }
            }
            let r2 = s.gyro[0] * s.gyro[0] + s.gyro[1] * s.gyro[1] + s.gyro[2] * s.gyro[2];
            if r2 > max_rate_sq {
                return Err(IngestError::RateLimit {
                    index,
                    rate: r2.sqrt(),
                    max_rate: self.config.max_rate,
                });
            }
            prev = Some(s.t_ns);
        }
        Ok(())
    }

    /// Validates, then applies, a batch; on error only the rejection counter moves.
    pub fn ingest(
        &mut self,
        samples: &[Sample],
        max_batch: usize,
    ) -> Result<IngestOk, IngestError> {
        if let Err(e) = self.validate(samples, max_batch) {
            if let Some(r) = e.reason() {
                let n = samples.len().max(1) as u64;
                self.counters.rejected[r.index()] += n;
            }
            return Err(e);
        }
        let history_ns = self.config.history_ns();
        self.history
            .reserve(samples.len().min(crate::history::MAX_HISTORY_ENTRIES));
        let mut gaps = 0;
        // A gyro stream validates its samples' acc and mag and ignores them.
        let fuses = self.config.estimator != EstimatorKind::Gyro;
        for s in samples {
            let sample = ImuSample {
                t_ns: s.t_ns,
                gyro: Vec3::from(s.gyro),
                acc: s.acc.filter(|_| fuses).map(Vec3::from),
                mag: s.mag.filter(|_| fuses).map(Vec3::from),
            };
            // Validated above: step cannot fail (times strictly increase).
            if let Ok(StepOutcome::Gap) = self.est.step(&sample) {
                gaps += 1;
            }
            self.history.push(
                HistoryEntry {
                    t_ns: s.t_ns,
                    q: self.est.attitude(),
                    body_rate: self.est.body_rate(),
                },
                history_ns,
            );
        }
        self.counters.accepted += samples.len() as u64;
        self.counters.gaps += gaps;
        Ok(IngestOk {
            accepted: samples.len(),
            t_ns: self.est.last_t_ns(),
            attitude: self.est.attitude(),
            gaps,
        })
    }

    pub fn attitude(&self) -> AttitudeView {
        AttitudeView {
            t_ns: self.est.last_t_ns(),
            attitude: self.est.attitude(),
            body_rate: self.est.body_rate(),
            body_angular_acceleration: self.est.body_angular_acceleration(),
            samples: self.counters.accepted,
            body: self.config.body,
            estimate: Some(self.est.view()),
        }
    }

    pub fn attitude_at(&self, t_ns: u64) -> Result<AttitudeView, HistoryError> {
        let i = self.history.at(t_ns)?;
        let after = (self.history.len() - 1 - i.index) as u64;
        Ok(AttitudeView {
            t_ns: Some(t_ns),
            attitude: i.q,
            body_rate: i.body_rate,
            body_angular_acceleration: Vec3::zeros(),
            samples: self.counters.accepted.saturating_sub(after),
            body: self.config.body,
            estimate: None,
        })
    }

    pub fn history(
        &self,
        from_t_ns: u64,
        to_t_ns: u64,
        limit: usize,
    ) -> Result<HistoryPage, HistoryError> {
        if from_t_ns > to_t_ns {
            return Err(HistoryError::InvertedRange { from_t_ns, to_t_ns });
        }
        let (entries, next_t_ns) = self.history.range(from_t_ns, to_t_ns, limit);
        Ok(HistoryPage { entries, next_t_ns })
    }

    pub fn view(&self) -> StreamView {
        StreamView {
            id: self.id.clone(),
            shm_key: self.shm_key,
            config: self.config,
            counters: self.counters,
            t_ns: self.est.last_t_ns(),
        }
    }
}
