//! The JSON bodies of CONTRACT.md as serde DTOs, field names exactly as written there.
//!
//! Requests reject unknown fields (`deny_unknown_fields`), so a typo such as
//! `"max_rte"` is an error (400) instead of a silently ignored setting. Responses
//! accept unknown fields when parsed, so a client built on this crate keeps working
//! when the daemon adds a field.
//!
//! Numbers: JSON has no NaN or Infinity literals, and serde_json refuses a literal
//! whose magnitude overflows `f64` (e.g. `1e999`: "number out of range") instead of
//! reading it as infinity, so a parsed request never holds a non-finite number. The
//! `all_finite` helpers exist for values that come from elsewhere (protobuf, code).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::{
    Mat3, Quat, Vec3, pb,
    samples::{self, NonFinite, Sample, ShapeError},
};

/// Media type of JSON request and response bodies.
pub const CONTENT_TYPE: &str = "application/json";

// ---------------------------------------------------------------------------
// Stream configuration
// ---------------------------------------------------------------------------

/// The frame a stream's gyro rates are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GyroFrame {
    /// `"body"`: rates along the body axes (a strapdown gyro); `q ← q ⊗ Δq`.
    Body,
    /// `"world"`: rates along the world axes; `q ← Δq ⊗ q`.
    World,
}

/// The integration scheme of a stream (CONTRACT.md, "Propagation semantics").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// `"euler"`: first order, eq. 5.15, then renormalised.
    Euler,
    /// `"exp"`: exact for a rate held constant over the interval, eq. 5.16.
    Exp,
    /// `"coning"`: higher order with the coning correction (the contract's default).
    Coning,
}

/// Which sensors a stream fuses (CONTRACT.md, "Estimation").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    /// `"gyro"` (default): the gyro alone, the v1 propagation.
    #[default]
    Gyro,
    /// `"imu"`: gyro + accelerometer (inclination corrected, heading integrated).
    Imu,
    /// `"marg"`: gyro + accelerometer + magnetometer (the whole attitude).
    Marg,
}

/// What one gyro sample is (CONTRACT.md, `rate_sample`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RateSample {
    /// `"instant"`: the rate at the instant `t_k` (the v1 semantics).
    #[default]
    Instant,
    /// `"mean"`: the mean rate over `(t_{k-1}, t_k]`.
    Mean,
}

/// Body of `PUT /v1/streams/{id}`: every field optional, a missing one takes the
/// daemon's default. Unknown fields are rejected.
///
/// `null` is read as "absent". The response echoes the resulting [`StreamConfig`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreamConfigRequest {
    /// Initial attitude `[x, y, z, w]`; normalised by the daemon; zero or
    /// non-finite is 422.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_attitude: Option<Quat>,
    /// Frame of the gyro rates, `"body"` or `"world"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_frame: Option<GyroFrame>,
    /// Integrator, `"euler"`, `"exp"` or `"coning"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator: Option<Integrator>,
    /// rad/s: a sample whose rate magnitude is above it is rejected (422).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_rate: Option<f64>,
    /// s: a gap between samples longer than this is not integrated across.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_gap_s: Option<f64>,
    /// s: how far back `?t_ns=` attitude queries reach.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub history_s: Option<f64>,
    /// The rigid body's parameters; missing members take their defaults.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyPatch>,
    /// Which sensors are fused: `"gyro"` (default), `"imu"` or `"marg"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<Estimator>,
    /// rad/s, subtracted from every rate (the start value when estimated).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_bias: Option<Vec3>,
    /// Whether the bias is estimated (default: false for gyro, true for imu/marg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate_bias: Option<bool>,
    /// `"instant"` (default for gyro) or `"mean"` (default for imu/marg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_sample: Option<RateSample>,
}

impl StreamConfigRequest {
    /// Checks every number present for NaN and infinities (the error names the field).
    pub fn all_finite(&self) -> Result<(), NonFinite> {
        if let Some(q) = &self.initial_attitude {
            finite_slice(q, "initial_attitude")?;
        }
        finite_opt(self.max_rate, "max_rate")?;
        finite_opt(self.max_gap_s, "max_gap_s")?;
        finite_opt(self.history_s, "history_s")?;
        if let Some(b) = &self.body {
            b.all_finite_with_prefix(BodyFieldNames::NESTED)?;
        }
        if let Some(b) = &self.gyro_bias {
            finite_slice(b, "gyro_bias")?;
        }
        Ok(())
    }
}

/// Body parameters in a request, any subset of them.
///
/// The body of `PATCH /v1/streams/{id}/body` (a missing member keeps its current
/// value), and the `body` member of [`StreamConfigRequest`] (a missing member takes
/// its default). Unknown fields are rejected.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyPatch {
    /// kg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// m, body coordinates: the point the fictitious forces act on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec3>,
    /// m/s, body coordinates: the point's velocity relative to the body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point_velocity: Option<Vec3>,
}

struct BodyFieldNames {
    mass: &'static str,
    point: &'static str,
    point_velocity: &'static str,
}

impl BodyFieldNames {
    const TOP: Self = Self {
        mass: "mass",
        point: "point",
        point_velocity: "point_velocity",
    };
    const NESTED: Self = Self {
        mass: "body.mass",
        point: "body.point",
        point_velocity: "body.point_velocity",
    };
}

impl BodyPatch {
    /// Checks every number present for NaN and infinities (the error names the field).
    pub fn all_finite(&self) -> Result<(), NonFinite> {
        self.all_finite_with_prefix(BodyFieldNames::TOP)
    }

    fn all_finite_with_prefix(&self, names: BodyFieldNames) -> Result<(), NonFinite> {
        finite_opt(self.mass, names.mass)?;
        if let Some(p) = &self.point {
            finite_slice(p, names.point)?;
        }
        if let Some(v) = &self.point_velocity {
            finite_slice(v, names.point_velocity)?;
        }
        Ok(())
    }
}

fn finite_opt(v: Option<f64>, field: &'static str) -> Result<(), NonFinite> {
    match v {
        Some(x) if !x.is_finite() => Err(NonFinite::in_field(field)),
        _ => Ok(()),
    }
}

fn finite_slice(v: &[f64], field: &'static str) -> Result<(), NonFinite> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(NonFinite::in_field(field))
    }
}

/// A stream's complete configuration, every default filled in: the `config` member
/// of a [`StreamDescription`].
///
/// It has the same field names as [`StreamConfigRequest`], so a client may send a
/// description's `config` back as a `PUT` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamConfig {
    /// Initial attitude `[x, y, z, w]`, as normalised by the daemon; `null` for
    /// an `imu`/`marg` stream given none (it starts from its first
    /// accelerometer/magnetometer sample).
    pub initial_attitude: Option<Quat>,
    /// Frame of the gyro rates.
    pub gyro_frame: GyroFrame,
    /// Integration scheme.
    pub integrator: Integrator,
    /// rad/s.
    pub max_rate: f64,
    /// s.
    pub max_gap_s: f64,
    /// s.
    pub history_s: f64,
    /// The rigid body.
    pub body: Body,
    /// Which sensors are fused (absent from a v1 daemon's answer: gyro).
    #[serde(default)]
    pub estimator: Estimator,
    /// rad/s, the configured bias (the start value when estimated).
    #[serde(default)]
    pub gyro_bias: Vec3,
    /// Whether the bias is estimated.
    #[serde(default)]
    pub estimate_bias: bool,
    /// What a gyro sample is.
    #[serde(default)]
    pub rate_sample: RateSample,
}

/// A rigid body's parameters, complete.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// kg.
    pub mass: f64,
    /// m, body coordinates.
    pub point: Vec3,
    /// m/s, body coordinates, relative to the body.
    pub point_velocity: Vec3,
}

/// Counters of one stream.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Samples accepted, all transports.
    pub accepted: u64,
    /// Samples rejected, all transports, by reason (e.g. `"non_finite"`); reasons
    /// with no rejection may be absent.
    #[serde(default)]
    pub rejected: BTreeMap<String, u64>,
    /// Gaps longer than `max_gap_s` that were not integrated across.
    pub gaps: u64,
    /// Samples accepted since the stream was created or last replaced (the
    /// attitude document's `samples`).
    pub samples: u64,
}

/// Response of `PUT`/`GET /v1/streams/{id}`: a stream's description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamDescription {
    /// The stream id.
    pub id: String,
    /// The configuration in force, every default filled in.
    pub config: StreamConfig,
    /// Identifies the stream on shared memory; the same for the stream's life,
    /// across restarts. A full u64: clients in languages whose JSON numbers are
    /// doubles must parse it as an integer (it may exceed 2^53).
    pub shm_key: u64,
    /// The stream's counters.
    pub counters: Counters,
}

/// Response of `GET /v1/streams`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StreamList {
    /// Every stream, ordered by id.
    pub streams: Vec<StreamDescription>,
}

// ---------------------------------------------------------------------------
// Samples
// ---------------------------------------------------------------------------

/// One sample: `{"t_ns": 1000000, "gyro": [wx, wy, wz], "acc": [..], "mag": [..]}`
/// (`acc` and `mag` optional).
///
/// Read only from a JSON object (see [`crate::strict`]): `gyro`, `acc` and `mag`
/// must have exactly 3 numbers, unknown and repeated members are errors (400);
/// `"acc": null` is the same as no `acc`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SampleJson {
    /// ns, strictly increasing per stream.
    pub t_ns: u64,
    /// rad/s, `[x, y, z]` in the stream's gyro frame.
    pub gyro: Vec3,
    /// m/s², `[x, y, z]` in body coordinates (specific force), when the sample has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acc: Option<Vec3>,
    /// `[x, y, z]` in body coordinates, any unit (the same for the whole stream),
    /// when the sample has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mag: Option<Vec3>,
}

impl SampleJson {
    /// A gyro-only sample.
    pub fn gyro(t_ns: u64, gyro: Vec3) -> Self {
        Self {
            t_ns,
            gyro,
            acc: None,
            mag: None,
        }
    }

    /// The first non-finite member, as `("gyro" | "acc" | "mag", axis)`.
    pub fn non_finite(&self) -> Option<(&'static str, usize)> {
        [
            ("gyro", Some(&self.gyro)),
            ("acc", self.acc.as_ref()),
            ("mag", self.mag.as_ref()),
        ]
        .into_iter()
        .find_map(|(name, v)| Some((name, v?.iter().position(|x| !x.is_finite())?)))
    }
}

impl From<Sample> for SampleJson {
    fn from((t_ns, gyro): Sample) -> Self {
        Self::gyro(t_ns, gyro)
    }
}

impl From<SampleJson> for Sample {
    /// The gyro part (`acc` and `mag` are dropped).
    fn from(s: SampleJson) -> Self {
        (s.t_ns, s.gyro)
    }
}

/// Body of `POST /v1/streams/{id}/samples` as JSON: `{"samples": [...]}`.
/// Read only from a JSON object (see [`crate::strict`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SamplesRequest {
    /// The batch, in order; atomic.
    pub samples: Vec<SampleJson>,
}

impl SamplesRequest {
    /// Checks every rate for NaN and infinities; the error names the first offending
    /// sample index and component.
    pub fn all_finite(&self) -> Result<(), NonFinite> {
        samples::check_json_finite(&self.samples)
    }

    /// The samples as plain `(t_ns, gyro)` pairs (`acc` and `mag` dropped).
    pub fn to_samples(&self) -> Vec<Sample> {
        self.samples.iter().map(|&s| s.into()).collect()
    }

    /// The same batch as protobuf columns (with `acc` and `mag`).
    pub fn to_pb(&self) -> pb::SampleBatch {
        samples::json_to_pb(&self.samples)
    }

    /// Reads a protobuf batch (with `acc` and `mag`); fails if its columns do
    /// not have matching lengths.
    pub fn from_pb(batch: &pb::SampleBatch) -> Result<Self, ShapeError> {
        Ok(Self {
            samples: samples::json_from_pb(batch)?,
        })
    }
}

/// One stream's batch inside a [`MultiSamplesRequest`]. Read only from a JSON
/// object (see [`crate::strict`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StreamSamples {
    /// The stream id.
    pub stream: String,
    /// The stream's samples, in order; atomic on their own.
    pub samples: Vec<SampleJson>,
}

impl StreamSamples {
    /// Reads one protobuf stream batch (an absent `batch` is an empty one).
    pub fn from_pb(batch: &pb::StreamBatch) -> Result<Self, ShapeError> {
        let samples = match &batch.batch {
            Some(b) => samples::json_from_pb(b)?,
            None => Vec::new(),
        };
        Ok(Self {
            stream: batch.stream.clone(),
            samples,
        })
    }

    /// The same batch as a protobuf message.
    pub fn to_pb(&self) -> pb::StreamBatch {
        pb::StreamBatch {
            stream: self.stream.clone(),
            batch: Some(samples::json_to_pb(&self.samples)),
        }
    }
}

/// Body of `POST /v1/samples` as JSON: `{"batches": [{"stream", "samples"}, ...]}`.
/// Read only from a JSON object (see [`crate::strict`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MultiSamplesRequest {
    /// The per-stream batches, in the order their results are reported.
    pub batches: Vec<StreamSamples>,
}

impl MultiSamplesRequest {
    /// The same request as a protobuf message.
    pub fn to_pb(&self) -> pb::MultiBatch {
        pb::MultiBatch {
            batches: self.batches.iter().map(StreamSamples::to_pb).collect(),
        }
    }

    /// Reads a protobuf request, failing on the first batch with mismatched columns
    /// (its index and the error). An adapter that wants per-batch outcomes for shape
    /// errors uses [`StreamSamples::from_pb`] on each batch instead.
    pub fn from_pb(multi: &pb::MultiBatch) -> Result<Self, (usize, ShapeError)> {
        let batches = multi
            .batches
            .iter()
            .enumerate()
            .map(|(i, b)| StreamSamples::from_pb(b).map_err(|e| (i, e)))
            .collect::<Result<_, _>>()?;
        Ok(Self { batches })
    }
}

/// 200 response of `POST /v1/streams/{id}/samples`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IngestResponse {
    /// Samples accepted from this batch (all of them: batches are atomic).
    pub accepted: u64,
    /// The stream's newest accepted sample time, ns: the batch's last one, or the
    /// previous one for an empty batch (`null` if the stream has none yet).
    pub t_ns: Option<u64>,
    /// The attitude after the batch, `[x, y, z, w]`.
    pub attitude: Quat,
}

/// The status an accepted batch reports inside a [`MultiIngestResponse`].
pub const STATUS_OK: u16 = 200;

/// One batch's outcome inside a [`MultiIngestResponse`]: either the
/// [`IngestResponse`] fields plus `"stream"` and `"status": 200`, or a problem
/// (`status`, `title`, `detail`, `type`, plus `"stream"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BatchOutcome {
    /// The batch was applied whole.
    Accepted(BatchAccepted),
    /// The batch was rejected whole; nothing of it was applied.
    Failed(BatchFailed),
}

impl BatchOutcome {
    /// An accepted batch of `stream` (status 200).
    pub fn accepted(stream: impl Into<String>, ingest: IngestResponse) -> Self {
        Self::Accepted(BatchAccepted {
            stream: stream.into(),
            status: STATUS_OK,
            ingest,
        })
    }

    /// A rejected batch of `stream`.
    pub fn failed(stream: impl Into<String>, problem: Problem) -> Self {
        Self::Failed(BatchFailed {
            stream: Some(stream.into()),
            problem,
        })
    }

    /// The HTTP status this batch would have had on its own.
    pub fn status(&self) -> u16 {
        match self {
            Self::Accepted(a) => a.status,
            Self::Failed(f) => f.problem.status,
        }
    }
}

/// An accepted batch inside a [`MultiIngestResponse`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchAccepted {
    /// The stream id, as in the request.
    pub stream: String,
    /// Always 200 ([`STATUS_OK`]).
    pub status: u16,
    /// `accepted`, `t_ns`, `attitude`.
    #[serde(flatten)]
    pub ingest: IngestResponse,
}

/// A rejected batch inside a [`MultiIngestResponse`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchFailed {
    /// The stream id, as in the request (absent only if the request had none to echo).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stream: Option<String>,
    /// The problem, exactly as the single-stream endpoint would have answered.
    #[serde(flatten)]
    pub problem: Problem,
}

/// Response of `POST /v1/samples`: one outcome per request batch, in order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiIngestResponse {
    /// One outcome per batch, in the order of the request.
    pub results: Vec<BatchOutcome>,
}

// ---------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------

/// Euler angles, rad, intrinsic Z-Y'-X'': `R = Rz(yaw) · Ry(pitch) · Rx(roll)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Euler {
    /// rad, about body x.
    pub roll: f64,
    /// rad, in `[-π/2, π/2]`.
    pub pitch: f64,
    /// rad, about world z.
    pub yaw: f64,
}

/// Response of `GET /v1/streams/{id}/attitude` (and each WebSocket message).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeDoc {
    /// ns: the newest accepted sample's time (or the queried time); `null` before
    /// the first sample.
    pub t_ns: Option<u64>,
    /// `[x, y, z, w]`, unit, body → world.
    pub quaternion: Quat,
    /// `R` as 3 rows, `v_world = R · v_body`.
    pub matrix: Mat3,
    /// Euler angles of `R`.
    pub euler: Euler,
    /// rad/s, body coordinates, bias-corrected.
    pub angular_velocity: Vec3,
    /// Samples accepted since the stream was created or last replaced.
    pub samples: u64,
    /// rad/s: the current bias estimate, or the configured value; `null` at a
    /// past time (and from a v1 daemon).
    #[serde(default)]
    pub gyro_bias: Option<Vec3>,
    /// rad/s: the largest standard deviation of the bias estimate over the
    /// three axes; `null` when the bias is not estimated, and at a past time.
    #[serde(default)]
    pub gyro_bias_sigma: Option<f64>,
    /// Rest detected at the newest sample; `null` at a past time.
    #[serde(default)]
    pub rest: Option<bool>,
    /// `marg`: a magnetic disturbance detected now (otherwise false); `null`
    /// at a past time.
    #[serde(default)]
    pub mag_disturbed: Option<bool>,
    /// rad², 9 numbers row-major: the covariance of the attitude error as a
    /// rotation vector about the world axes (the layout of ROS
    /// `sensor_msgs/Imu`); `null` where no uncertainty is kept, and at a past time.
    #[serde(default)]
    pub orientation_covariance: Option<[f64; 9]>,
}

/// One entry of a history listing: what `?t_ns=T` answers at that sample
/// time, attitude and rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistorySample {
    /// ns: the sample's time.
    pub t_ns: u64,
    /// `[x, y, z, w]`, unit, body → world.
    pub quaternion: Quat,
    /// rad/s, body coordinates, bias-corrected.
    pub angular_velocity: Vec3,
}

/// Response of `GET /v1/streams/{id}/history`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HistoryDoc {
    /// Kept entries between the bounds, oldest first (at most 100,000).
    pub samples: Vec<HistorySample>,
    /// When more entries remain: the `from_t_ns` (inclusive) that continues
    /// the listing; `null` when this answer ends it.
    pub next_t_ns: Option<u64>,
}

/// Query of `GET /v1/streams/{id}/history`: both bounds inclusive, each optional.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HistoryQuery {
    /// ns: the oldest time listed (absent: from the oldest kept; `605` or
    /// `605.0`: see [`crate::time`]).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::time::de_query_t_ns"
    )]
    pub from_t_ns: Option<u64>,
    /// ns: the newest time listed (absent: to the newest).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::time::de_query_t_ns"
    )]
    pub to_t_ns: Option<u64>,
}

fn fixed<const N: usize>(field: &'static str, v: &[f64]) -> Result<[f64; N], ShapeError> {
    v.try_into().map_err(|_| ShapeError::Length {
        field,
        expected: N,
        found: v.len(),
    })
}

impl From<&AttitudeDoc> for pb::Attitude {
    fn from(a: &AttitudeDoc) -> Self {
        Self {
            t_ns: a.t_ns,
            quaternion: a.quaternion.to_vec(),
            matrix: a.matrix.iter().flatten().copied().collect(),
            roll: a.euler.roll,
            pitch: a.euler.pitch,
            yaw: a.euler.yaw,
            angular_velocity: a.angular_velocity.to_vec(),
            samples: a.samples,
            gyro_bias: a.gyro_bias.map_or_else(Vec::new, |b| b.to_vec()),
            gyro_bias_sigma: a.gyro_bias_sigma,
            rest: a.rest,
            mag_disturbed: a.mag_disturbed,
            orientation_covariance: a
                .orientation_covariance
                .map_or_else(Vec::new, |c| c.to_vec()),
        }
    }
}

/// An optional fixed-size field: empty is absent, otherwise exactly `N` values.
fn fixed_opt<const N: usize>(
    field: &'static str,
    v: &[f64],
) -> Result<Option<[f64; N]>, ShapeError> {
    if v.is_empty() {
        Ok(None)
    } else {
        fixed(field, v).map(Some)
    }
}

impl TryFrom<&pb::Attitude> for AttitudeDoc {
    type Error = ShapeError;

    fn try_from(a: &pb::Attitude) -> Result<Self, ShapeError> {
        let m: [f64; 9] = fixed("matrix", &a.matrix)?;
        Ok(Self {
            t_ns: a.t_ns,
            quaternion: fixed("quaternion", &a.quaternion)?,
            matrix: [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]],
            euler: Euler {
                roll: a.roll,
                pitch: a.pitch,
                yaw: a.yaw,
            },
            angular_velocity: fixed("angular_velocity", &a.angular_velocity)?,
            samples: a.samples,
            gyro_bias: fixed_opt("gyro_bias", &a.gyro_bias)?,
            gyro_bias_sigma: a.gyro_bias_sigma,
            rest: a.rest,
            mag_disturbed: a.mag_disturbed,
            orientation_covariance: fixed_opt("orientation_covariance", &a.orientation_covariance)?,
        })
    }
}

/// Query of `GET /v1/streams/{id}/attitude`: `?t_ns=T` asks for the attitude at
/// time T from the kept history (absent: the newest).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AttitudeQuery {
    /// ns (`605` or `605.0`: see [`crate::time`]).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::time::de_query_t_ns"
    )]
    pub t_ns: Option<u64>,
}

/// Query of `GET /v1/streams/{id}/ws`: `?max_hz=` caps the push rate (default 50).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WsQuery {
    /// Hz: at most this many attitude messages a second.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_hz: Option<f64>,
}

/// Fictitious forces in one frame, N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForceSet {
    /// `−m ω×(ω×r)`.
    pub centrifugal: Vec3,
    /// `−2m ω×v`.
    pub coriolis: Vec3,
    /// `−m α×r`.
    pub euler: Vec3,
    /// The sum of the three.
    pub total: Vec3,
}

/// Response of `GET /v1/streams/{id}/forces`: fictitious forces on the body's point
/// at the newest sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForcesDoc {
    /// ns: the newest accepted sample's time; `null` before the first sample.
    pub t_ns: Option<u64>,
    /// kg.
    pub mass: f64,
    /// m, body coordinates.
    pub point: Vec3,
    /// m/s, body coordinates, relative to the body.
    pub point_velocity: Vec3,
    /// rad/s, body coordinates (ω).
    pub angular_velocity: Vec3,
    /// rad/s², body coordinates (α, the derivative of the body rate).
    pub angular_acceleration: Vec3,
    /// The forces in body coordinates.
    pub body: ForceSet,
    /// The same forces in world coordinates (`R ·` each).
    pub world: ForceSet,
}

// ---------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------

/// `"about:blank"`, the RFC 9457 default problem type.
pub const ABOUT_BLANK: &str = "about:blank";

fn about_blank() -> String {
    ABOUT_BLANK.to_owned()
}

/// An RFC 9457 problem document: the body of every 4xx/5xx answer.
///
/// `type`, `title`, `status` and `detail` are always written; `instance` and `index`
/// when set; any other extension member (e.g. `"range"` for a time query outside
/// the history, `"errors"`) lives in [`Problem::extensions`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Problem {
    /// A URI naming the problem type (`"about:blank"` when none is more precise).
    #[serde(rename = "type", default = "about_blank")]
    pub type_uri: String,
    /// Short, human-readable summary of the problem type.
    #[serde(default)]
    pub title: String,
    /// The HTTP status code.
    pub status: u16,
    /// Human-readable explanation of this occurrence, e.g. `"t_ns 5 is not after 7"`.
    #[serde(default)]
    pub detail: String,
    /// A URI identifying this occurrence (e.g. the request path).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    /// Index of the offending sample within its batch, so a client can tell which
    /// sample was wrong.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub index: Option<u64>,
    /// Any other extension members, written at the top level of the document.
    #[serde(flatten)]
    pub extensions: Map<String, Value>,
}

impl Problem {
    /// Media type of problem documents.
    pub const CONTENT_TYPE: &'static str = "application/problem+json";

    /// A problem of type `about:blank` with no extension members.
    pub fn new(status: u16, title: impl Into<String>, detail: impl Into<String>) -> Self {
        Self {
            type_uri: about_blank(),
            title: title.into(),
            status,
            detail: detail.into(),
            instance: None,
            index: None,
            extensions: Map::new(),
        }
    }

    /// Sets the problem type URI.
    #[must_use]
    pub fn with_type(mut self, type_uri: impl Into<String>) -> Self {
        self.type_uri = type_uri.into();
        self
    }

    /// Sets the `instance` member.
    #[must_use]
    pub fn with_instance(mut self, instance: impl Into<String>) -> Self {
        self.instance = Some(instance.into());
        self
    }

    /// Sets the `index` member (offending sample within its batch).
    #[must_use]
    pub fn with_index(mut self, index: u64) -> Self {
        self.index = Some(index);
        self
    }

    /// Adds an extension member; a key that names a standard member (`type`,
    /// `title`, `status`, `detail`, `instance`, `index`) is ignored, so the standard
    /// members cannot be written twice.
    #[must_use]
    pub fn with_extension(mut self, key: impl Into<String>, value: impl Into<Value>) -> Self {
        let key = key.into();
        if !matches!(
            key.as_str(),
            "type" | "title" | "status" | "detail" | "instance" | "index"
        ) {
            self.extensions.insert(key, value.into());
        }
        self
    }
}
