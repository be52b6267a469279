//! The `#[repr(C)]` shared-memory payloads of `proto/shm.md` and
//! `proto/orientd_shm.h` (feature `shm`), and the service names built from a prefix.
//!
//! These structs are byte-for-byte the C header's: same field order, sizes,
//! alignments and offsets (checked by `tests/system/shm_layout.rs` against the
//! `_Static_assert`s in the header), and each carries the iceoryx2 type name
//! that every client — Rust, C, Python ctypes — must announce, so that services
//! opened from different languages match (iceoryx2 compares type name, size and
//! alignment).
//!
//! Everything here is plain data: no engine, no validation beyond what a
//! client needs to build a message. A client (the load harness, a robot) uses
//! this module alone.

// No `unsafe` is written here. The ZeroCopySend derive emits its own
// `unsafe impl` (which the workspace's `unsafe_code` lint does not flag, being
// macro-generated); it is sound because every payload is `#[repr(C)]`, `Copy`,
// made only of integers and `f64`s, and holds no pointers or references, so it
// is valid in any process that maps the segment — what ZeroCopySend requires.

use iceoryx2::prelude::ZeroCopySend;

/// iceoryx2 type name of [`GyroSample`].
pub const GYRO_SAMPLE_TYPE_NAME: &str = "orientd.v1.GyroSample";
/// iceoryx2 type name of [`GyroBatchHeader`] (the user header of a gyro batch).
pub const GYRO_BATCH_HEADER_TYPE_NAME: &str = "orientd.v1.GyroBatchHeader";
/// iceoryx2 type name of [`IngestResult`].
pub const INGEST_RESULT_TYPE_NAME: &str = "orientd.v1.IngestResult";
/// iceoryx2 type name of [`Attitude`].
pub const ATTITUDE_TYPE_NAME: &str = "orientd.v1.Attitude";
/// iceoryx2 type name of [`SensorSample`] (contract v1.1).
pub const SENSOR_SAMPLE_TYPE_NAME: &str = "orientd.v1.SensorSample";
/// iceoryx2 type name of [`EstimatedAttitude`] (contract v1.1).
pub const ESTIMATED_ATTITUDE_TYPE_NAME: &str = "orientd.v1.EstimatedAttitude";

/// One gyro sample, 32 bytes: the element type of a gyro batch slice.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("orientd.v1.GyroSample")]
#[repr(C)]
pub struct GyroSample {
    /// ns, any epoch, strictly increasing per stream.
    pub t_ns: u64,
    /// rad/s `[x, y, z]`, in the stream's `gyro_frame`.
    pub gyro: [f64; 3],
}

/// [`SensorSample::flags`]: `acc` holds an accelerometer reading.
pub const SAMPLE_HAS_ACC: u32 = 1;
/// [`SensorSample::flags`]: `mag` holds a magnetometer reading.
pub const SAMPLE_HAS_MAG: u32 = 2;
/// Every bit [`SensorSample::flags`] may have; a sample with another bit set
/// (or a non-zero `reserved`) makes its batch malformed ([`STATUS_MALFORMED`]).
pub const SAMPLE_FLAGS: u32 = SAMPLE_HAS_ACC | SAMPLE_HAS_MAG;

/// One sample with optional accelerometer and magnetometer readings, 88
/// bytes: the element type of a batch slice on `{prefix}/v1/samples`
/// (contract v1.1). A sample with `flags` 0 is exactly a [`GyroSample`].
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("orientd.v1.SensorSample")]
#[repr(C)]
pub struct SensorSample {
    /// ns, any epoch, strictly increasing per stream.
    pub t_ns: u64,
    /// Which of `acc` and `mag` are present (`SAMPLE_HAS_*`).
    pub flags: u32,
    /// Zero.
    pub reserved: u32,
    /// rad/s `[x, y, z]`, in the stream's `gyro_frame`.
    pub gyro: [f64; 3],
    /// m/s² `[x, y, z]`, specific force (about `[0, 0, 9.81]` level and
    /// still); read only with [`SAMPLE_HAS_ACC`].
    pub acc: [f64; 3],
    /// `[x, y, z]`, any unit (the same for the whole stream); read only with
    /// [`SAMPLE_HAS_MAG`].
    pub mag: [f64; 3],
}

/// The user header of a gyro batch, 16 bytes: which stream the slice is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("orientd.v1.GyroBatchHeader")]
#[repr(C)]
pub struct GyroBatchHeader {
    /// The stream's `shm_key` (from `PUT`/`GET /v1/streams/{id}`).
    pub shm_key: u64,
    /// Chosen by the client, echoed in the batch's [`IngestResult`] so the
    /// client can match outcomes to batches (the daemon does not interpret it).
    pub batch_seq: u64,
}

/// [`IngestResult::status`]: the batch was applied.
pub const STATUS_ACCEPTED: u32 = 0;
/// [`IngestResult::status`]: a `t_ns` not after the previous one (HTTP 409).
pub const STATUS_OUT_OF_ORDER: u32 = 1;
/// [`IngestResult::status`]: a non-finite rate component (HTTP 422).
pub const STATUS_NON_FINITE: u32 = 2;
/// [`IngestResult::status`]: `|gyro| > max_rate` (HTTP 422).
pub const STATUS_RATE_LIMIT: u32 = 3;
/// [`IngestResult::status`]: more samples than the batch limit (HTTP 413).
pub const STATUS_TOO_LARGE: u32 = 4;
/// [`IngestResult::status`]: the message's shape was wrong (a
/// [`SensorSample`] with an unknown flag bit or a non-zero `reserved`).
pub const STATUS_MALFORMED: u32 = 5;
/// [`IngestResult::status`]: no stream has this `shm_key` (HTTP 404).
pub const STATUS_UNKNOWN_STREAM: u32 = 6;

/// [`IngestResult::index`] when no single sample is to blame.
pub const NO_INDEX: u32 = u32::MAX;

/// The daemon's answer to one gyro batch, 40 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("orientd.v1.IngestResult")]
#[repr(C)]
pub struct IngestResult {
    /// The batch's `shm_key`.
    pub shm_key: u64,
    /// The batch's `batch_seq`.
    pub batch_seq: u64,
    /// Samples applied (the whole batch, or 0).
    pub accepted: u64,
    /// Newest accepted `t_ns` of the stream after the batch (0 if none yet).
    pub t_ns: u64,
    /// One of the `STATUS_*` constants.
    pub status: u32,
    /// Index of the offending sample in the batch, or [`NO_INDEX`].
    pub index: u32,
}

/// [`Attitude::flags`]: `t_ns` is valid (the stream has had a sample).
pub const ATTITUDE_HAS_T: u32 = 1;

/// One stream's state after an update, 280 bytes. Vectors are body
/// coordinates unless named otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("orientd.v1.Attitude")]
#[repr(C)]
pub struct Attitude {
    /// The stream's `shm_key`.
    pub shm_key: u64,
    /// Newest sample time, ns (meaningful only with [`ATTITUDE_HAS_T`]).
    pub t_ns: u64,
    /// Samples accepted since the stream was created or last replaced.
    pub samples: u64,
    /// Bit set of `ATTITUDE_*` flags.
    pub flags: u32,
    /// Zero; keeps the f64s 8-aligned without implicit padding.
    pub reserved: u32,
    /// Attitude `[x, y, z, w]`, body → world (tf2 convention).
    pub quaternion: [f64; 4],
    /// Rotation matrix, row-major: `v_world = R · v_body`.
    pub matrix: [f64; 9],
    /// Body rate, rad/s.
    pub angular_velocity: [f64; 3],
    /// Its derivative, rad/s².
    pub angular_acceleration: [f64; 3],
    /// Body-frame fictitious forces on the body's point, N: `−m ω×(ω×r)`.
    pub centrifugal: [f64; 3],
    /// `−2m ω×v`, N.
    pub coriolis: [f64; 3],
    /// `−m α×r`, N.
    pub euler: [f64; 3],
    /// The sum of the three, N.
    pub total: [f64; 3],
}

/// [`EstimatedAttitude::flags`]: rest detected at the newest sample.
pub const ESTIMATE_REST: u32 = 1;
/// [`EstimatedAttitude::flags`]: `marg`: a magnetic disturbance detected now.
pub const ESTIMATE_MAG_DISTURBED: u32 = 2;
/// [`EstimatedAttitude::flags`]: `gyro_bias_sigma` is valid (the bias is estimated).
pub const ESTIMATE_HAS_BIAS_SIGMA: u32 = 4;
/// [`EstimatedAttitude::flags`]: `orientation_covariance` is valid (the
/// estimator keeps an uncertainty).
pub const ESTIMATE_HAS_COVARIANCE: u32 = 8;

/// One stream's state after an update with the estimate (contract v1.1),
/// 392 bytes: the [`Attitude`] followed by the fields the HTTP attitude
/// document adds. A field without its flag is zero (JSON: `null`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("orientd.v1.EstimatedAttitude")]
#[repr(C)]
pub struct EstimatedAttitude {
    /// The same message the attitude services carry.
    pub attitude: Attitude,
    /// Bit set of `ESTIMATE_*` flags.
    pub flags: u32,
    /// Zero.
    pub reserved: u32,
    /// rad/s: the current bias estimate, or the configured value.
    pub gyro_bias: [f64; 3],
    /// rad/s: the largest standard deviation of the bias estimate over the
    /// three axes (with [`ESTIMATE_HAS_BIAS_SIGMA`]).
    pub gyro_bias_sigma: f64,
    /// rad², row-major: the covariance of the attitude error as a rotation
    /// vector about the world axes (with [`ESTIMATE_HAS_COVARIANCE`]).
    pub orientation_covariance: [f64; 9],
}

/// iceoryx2 service names for one daemon instance (its `--shm-prefix`).
///
/// Publish-subscribe and event services with the same name are distinct
/// services in iceoryx2 (they differ in messaging pattern); orientd pairs them:
/// the event service of a name wakes the listeners of the data service of the
/// same name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
}

impl ServiceNames {
    /// Names under `prefix` (the daemon's default is `"orientd"`).
    #[must_use]
    pub fn new(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_string(),
        }
    }

    /// The prefix.
    #[must_use]
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// `{prefix}/v1/gyro`: clients publish `[GyroSample]` slices with a
    /// [`GyroBatchHeader`] user header (and notify the event service of the same name).
    #[must_use]
    pub fn gyro(&self) -> String {
        format!("{}/v1/gyro", self.prefix)
    }

    /// `{prefix}/v1/samples` (contract v1.1): clients publish
    /// `[SensorSample]` slices with a [`GyroBatchHeader`] user header (and
    /// notify the event service of the same name); results go to
    /// [`ServiceNames::results`] like the gyro service's.
    #[must_use]
    pub fn samples(&self) -> String {
        format!("{}/v1/samples", self.prefix)
    }

    /// `{prefix}/v1/gyro/results`: the daemon publishes one [`IngestResult`]
    /// per batch (from either ingest service), and notifies the event service
    /// of the same name after each pass over them.
    #[must_use]
    pub fn results(&self) -> String {
        format!("{}/v1/gyro/results", self.prefix)
    }

    /// `{prefix}/v1/streams/{shm_key}/attitude` (decimal key): the daemon
    /// publishes the stream's [`Attitude`] on every update (history 1) and
    /// notifies the event service of the same name.
    #[must_use]
    pub fn attitude(&self, shm_key: u64) -> String {
        format!("{}/v1/streams/{shm_key}/attitude", self.prefix)
    }

    /// `{prefix}/v1/attitudes`: the daemon publishes every stream's
    /// [`Attitude`] on every update (one service for all streams: filter by
    /// `shm_key`) and notifies the event service of the same name. No history.
    #[must_use]
    pub fn attitudes(&self) -> String {
        format!("{}/v1/attitudes", self.prefix)
    }

    /// `{prefix}/v1/estimates` (contract v1.1): the daemon publishes every
    /// stream's [`EstimatedAttitude`] on every update (filter by `shm_key`)
    /// and notifies the event service of the same name. No history.
    #[must_use]
    pub fn estimates(&self) -> String {
        format!("{}/v1/estimates", self.prefix)
    }

    /// `{prefix}/v1/daemon/wake`: the daemon's private event service (its
    /// sink wakes its shared-memory thread). Not for clients.
    #[must_use]
    pub fn wake(&self) -> String {
        format!("{}/v1/daemon/wake", self.prefix)
    }
}
