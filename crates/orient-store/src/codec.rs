//! The value encodings: a stream's state record (everything of a
//! [`StreamSnapshot`] but the history entries) and one history row; both
//! explicit, little-endian and checksummed, with validating decoders.
//!
//! # State record (table `streams`, key = the stream id)
//! Framing (fixed for every version, so a reader can always check it):
//! `[u16 version][body …][u32 crc32]`, where the CRC (IEEE, as `crc32fast`
//! computes it) covers every byte before it, version included.
//!
//! Body of version 3 (all integers and `f64`s little-endian; `f64` is its IEEE
//! bit pattern, so values round-trip bit for bit); the rows marked v3 are
//! not in version 2:
//!
//! | field | encoding |
//! | --- | --- |
//! | id | `u16` length, then that many ASCII bytes (must equal the key) |
//! | shm_key | `u64` |
//! | epoch | `u64` (see [`StreamSnapshot::epoch`]) |
//! | config.initial_attitude | 4 × `f64`, `[x, y, z, w]` (v3: all zero when absent) |
//! | config.gyro_frame | `u8`: 0 body, 1 world |
//! | config.integrator | `u8`: 0 euler, 1 exp, 2 coning |
//! | config.max_rate, max_gap_s, history_s | 3 × `f64` |
//! | config.body | `f64` mass_kg, 3 × `f64` point_m, 3 × `f64` point_velocity_mps |
//! | v3: config.initial_attitude present | `u8`: 0 absent (from the sensors), 1 present |
//! | v3: config.estimator | `u8`: 0 gyro, 1 imu, 2 marg |
//! | v3: config.gyro_bias | 3 × `f64` |
//! | v3: config.estimate_bias | `u8`: 0 or 1 |
//! | v3: config.rate_sample | `u8`: 0 instant, 1 mean |
//! | propagator.q | 4 × `f64`, `[x, y, z, w]` |
//! | propagator.len | `u8`, ≤ 3 |
//! | propagator.knots | always 3 × (`u64` t_ns, 3 × `f64` rate): unused knots too, so that a restored state compares equal |
//! | v3: estimator.filter | `u32` count n (≤ [`MAX_FILTER_LEN`]), then n × `f64` (bit patterns, kept as they are: the estimator's own layout) |
//! | counters.accepted, counters.gaps | 2 × `u64` |
//! | counters.rejected | `u8` count n (≤ the engine's reasons), then n × `u64` in `RejectReason::ALL` order; reasons added later read as 0 |
//! | kept history | `u64` count, `u64` oldest t_ns, `u64` newest t_ns (0, 0 when the count is 0): the range of the stream's rows in `history` |
//!
//! Version 2 (before estimation) is still read: its streams are `gyro`
//! streams with the defaults (no bias, `instant` rates, an empty filter
//! state), which is exactly what they were. Version 1 (the whole history
//! inline, no epoch) is no longer read.
//!
//! # History row (table `history`, key = `(stream id, t_ns)`)
//! `[4 × f64 q (x, y, z, w)][3 × f64 body_rate][u32 crc32]`:
//! [`HISTORY_ROW_BYTES`] = 60 bytes. The sample time is the key's; the CRC
//! covers the key's id bytes, its `t_ns` (`u64` LE) and the 56 value bytes,
//! so a row copied under another key fails too. The row layout is fixed by
//! the database layout version ([`crate::LAYOUT_VERSION`]), so rows carry no
//! version of their own.
//!
//! # Checks
//! The decoders never panic and never allocate more than the bytes read
//! justify: every length is checked against the bytes that remain. Beyond the
//! framing they check what the engine relies on: the id is a valid stream id
//! equal to the key, the configuration passes [`StreamConfig::validate`],
//! every float is finite, `len ≤ 3`, knot times strictly increase, the kept
//! range is coherent, and ([`Record::with_history`]) the rows found are
//! exactly the kept range: as many as the count, from the oldest to the
//! newest time, strictly increasing.

use orient_core::integrate::{Knot, PropagatorState};
use orient_core::quat::{Quat, Vec3, from_xyzw, to_xyzw};
use orient_engine::{
    Body, Counters, EstimatorKind, EstimatorState, GyroFrame, HistoryEntry, Integrator, RateSample,
    RawBody, RawStreamConfig, RejectReason, StreamConfig, StreamId, StreamSnapshot,
};

/// The record version this build writes.
pub const FORMAT_VERSION: u16 = 3;

/// The older record version this build still reads (see the module docs).
pub const FORMAT_VERSION_V2: u16 = 2;

/// The most numbers an estimator's filter state may hold in a record (a
/// bound for the decoder; the estimator keeps a few dozen).
pub const MAX_FILTER_LEN: usize = 4096;

/// Bytes of one history row's value (the time is in the key).
pub const HISTORY_ROW_BYTES: usize = 4 * 8 + 3 * 8 + 4;

/// One history row's value, as written.
pub type HistoryRow = [u8; HISTORY_ROW_BYTES];

/// Bytes of a state record but its id (version, fixed body, CRC), for a
/// record with all of the engine's rejection reasons.
const FIXED_BYTES: usize = 2 // version
    + 2 // id length
    + 8 // shm_key
    + 8 // epoch
    + 4 * 8 + 1 + 1 + 3 * 8 + 7 * 8 // config
    + 1 + 1 + 3 * 8 + 1 + 1 // config (v3): attitude flag, estimator, bias, estimate_bias, rate_sample
    + 4 * 8 + 1 + 3 * (8 + 3 * 8) // propagator
    + 4 // filter count (its numbers: 8 bytes each on top)
    + 8 + 8 + 1 + RejectReason::ALL.len() * 8 // counters
    + 3 * 8 // kept history: count, oldest, newest
    + 4; // crc

/// Why a stored record could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The record ended before the named field.
    #[error("record is truncated: it ends before {field}")]
    Truncated {
        /// The field that did not fit.
        field: &'static str,
    },
    /// The CRC-32 trailer does not match the bytes (a damaged value).
    #[error("checksum mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    Checksum {
        /// CRC in the record.
        stored: u32,
        /// CRC of the record's bytes.
        computed: u32,
    },
    /// A record version this build does not know (written by a newer build,
    /// or damaged).
    #[error("unknown record version {found} (this build reads versions 2 to {supported})")]
    UnknownVersion {
        /// The version in the record.
        found: u16,
        /// [`FORMAT_VERSION`].
        supported: u16,
    },
    /// Bytes left over after the last field.
    #[error("{count} unexpected bytes after the record's last field")]
    TrailingBytes {
        /// How many.
        count: usize,
    },
    /// A field holds a value the engine cannot hold.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

fn invalid(field: &'static str, reason: impl Into<String>) -> DecodeError {
    DecodeError::Invalid {
        field,
        reason: reason.into(),
    }
}

/// The kept history as the state record describes it: the rows of the stream
/// are exactly `count` entries from `oldest_t_ns` to `newest_t_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kept {
    /// Number of history rows (≥ 1).
    pub count: u64,
    /// Time of the oldest row.
    pub oldest_t_ns: u64,
    /// Time of the newest row (the propagator's last sample time).
    pub newest_t_ns: u64,
}

/// A decoded state record: the snapshot without its history entries, and the
/// range of history rows it needs ([`Record::with_history`] joins them).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Everything but `history`, which is empty.
    pub snapshot: StreamSnapshot,
    /// The kept history's range; `None` when it is empty.
    pub kept: Option<Kept>,
}

impl Record {
    /// The full snapshot, with `entries` (the stream's rows in key order) as
    /// its history, after checking that they are exactly the kept range.
    pub fn with_history(self, entries: Vec<HistoryEntry>) -> Result<StreamSnapshot, DecodeError> {
        let found = (entries.len() as u64, entries.first(), entries.last());
        match (self.kept, found) {
            (None, (0, _, _)) => {}
            (Some(k), (n, Some(first), Some(last)))
                if n == k.count && first.t_ns == k.oldest_t_ns && last.t_ns == k.newest_t_ns => {}
            (kept, (n, first, last)) => {
                return Err(invalid(
                    "history",
                    format!(
                        "the record keeps {kept:?}, the rows are {n} from {:?} to {:?}",
                        first.map(|e| e.t_ns),
                        last.map(|e| e.t_ns)
                    ),
                ));
            }
        }
        if entries.windows(2).any(|w| w[1].t_ns <= w[0].t_ns) {
            return Err(invalid("history", "times do not strictly increase"));
        }
        Ok(StreamSnapshot {
            history: entries,
            ..self.snapshot
        })
    }
}

/// The encoded size of `snap`'s state record, in bytes (its history rows are
/// [`HISTORY_ROW_BYTES`] each on top).
#[must_use]
pub fn encoded_len(snap: &StreamSnapshot) -> usize {
    FIXED_BYTES + snap.id.len() + 8 * snap.estimator.filter.len().min(MAX_FILTER_LEN)
}

/// Encodes `snap`'s state record (the current [`FORMAT_VERSION`]; its
/// history entries are not in it, only their range) into a new buffer.
///
/// An id longer than `u16::MAX` bytes cannot occur (the engine's ids are at
/// most 128 bytes); it would be cut, and the record would then fail to decode.
/// Likewise a filter state longer than [`MAX_FILTER_LEN`] numbers.
#[must_use]
pub fn encode(snap: &StreamSnapshot) -> Vec<u8> {
    let mut out = Vec::new();
    encode_into(snap, &mut out);
    out
}

/// Encodes `snap`'s state record into `out`, replacing its contents (reuse one
/// buffer for many records).
pub fn encode_into(snap: &StreamSnapshot, out: &mut Vec<u8>) {
    out.clear();
    out.reserve(encoded_len(snap));
    let mut w = Writer(out);
    w.u16(FORMAT_VERSION);
    let id = snap.id.as_bytes();
    let id = &id[..id.len().min(usize::from(u16::MAX))];
    w.u16(id.len() as u16);
    w.0.extend_from_slice(id);
    w.u64(snap.shm_key);
    w.u64(snap.epoch);

    let c = &snap.config;
    w.quat(&c.initial_attitude.unwrap_or(Quat::new(0.0, 0.0, 0.0, 0.0)));
    w.u8(match c.gyro_frame {
        GyroFrame::Body => 0,
        GyroFrame::World => 1,
    });
    w.u8(match c.integrator {
        Integrator::Euler => 0,
        Integrator::Exp => 1,
        Integrator::Coning => 2,
    });
    w.f64(c.max_rate);
    w.f64(c.max_gap_s);
    w.f64(c.history_s);
    w.f64(c.body.mass_kg);
    w.vec3(&c.body.point_m);
    w.vec3(&c.body.point_velocity_mps);
    w.u8(u8::from(c.initial_attitude.is_some()));
    w.u8(match c.estimator {
        EstimatorKind::Gyro => 0,
        EstimatorKind::Imu => 1,
        EstimatorKind::Marg => 2,
    });
    w.vec3(&c.gyro_bias);
    w.u8(u8::from(c.estimate_bias));
    w.u8(match c.rate_sample {
        RateSample::Instant => 0,
        RateSample::Mean => 1,
    });

    let p = &snap.estimator.propagator;
    w.quat(&p.q);
    w.u8(p.len);
    for k in &p.knots {
        w.u64(k.t_ns);
        w.vec3(&k.rate);
    }
    let filter = &snap.estimator.filter[..snap.estimator.filter.len().min(MAX_FILTER_LEN)];
    w.u32(filter.len() as u32);
    for &x in filter {
        w.u64(x.to_bits());
    }

    let k = &snap.counters;
    w.u64(k.accepted);
    w.u64(k.gaps);
    w.u8(k.rejected.len() as u8);
    for &r in &k.rejected {
        w.u64(r);
    }

    w.u64(snap.history.len() as u64);
    w.u64(snap.history.first().map_or(0, |e| e.t_ns));
    w.u64(snap.history.last().map_or(0, |e| e.t_ns));
    let crc = crc32fast::hash(w.0);
    w.u32(crc);
}

fn row_crc(id: &str, t_ns: u64, body: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(id.as_bytes());
    h.update(&t_ns.to_le_bytes());
    h.update(body);
    h.finalize()
}

/// Encodes history entry `e` of stream `id` as its row's value (the key is
/// `(id, e.t_ns)`).
#[must_use]
pub fn encode_row(id: &str, e: &HistoryEntry) -> HistoryRow {
    let mut v = Vec::with_capacity(HISTORY_ROW_BYTES);
    let mut w = Writer(&mut v);
    w.quat(&e.q);
    w.vec3(&e.body_rate);
    let crc = row_crc(id, e.t_ns, w.0);
    w.u32(crc);
    let mut out = [0u8; HISTORY_ROW_BYTES];
    out.copy_from_slice(&v);
    out
}

/// Decodes the history row stored under `(id, t_ns)`.
pub fn decode_row(id: &str, t_ns: u64, bytes: &[u8]) -> Result<HistoryEntry, DecodeError> {
    if bytes.len() < HISTORY_ROW_BYTES {
        return Err(DecodeError::Truncated {
            field: "history row",
        });
    }
    if bytes.len() > HISTORY_ROW_BYTES {
        return Err(DecodeError::TrailingBytes {
            count: bytes.len() - HISTORY_ROW_BYTES,
        });
    }
    let (body, crc) = bytes.split_at(HISTORY_ROW_BYTES - 4);
    let stored = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    let computed = row_crc(id, t_ns, body);
    if stored != computed {
        return Err(DecodeError::Checksum { stored, computed });
    }
    let mut r = Reader { buf: body };
    Ok(HistoryEntry {
        t_ns,
        q: from_xyzw(r.xyzw("history row")?),
        body_rate: r.vec3("history row")?,
    })
}

struct Writer<'a>(&'a mut Vec<u8>);

impl Writer<'_> {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn vec3(&mut self, v: &Vec3) {
        self.f64(v.x);
        self.f64(v.y);
        self.f64(v.z);
    }
    fn quat(&mut self, q: &Quat) {
        for x in to_xyzw(q) {
            self.f64(x);
        }
    }
}

struct Reader<'a> {
    buf: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], DecodeError> {
        let (head, rest) = self
            .buf
            .split_first_chunk::<N>()
            .ok_or(DecodeError::Truncated { field })?;
        self.buf = rest;
        Ok(*head)
    }
    fn bytes(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], DecodeError> {
        if self.buf.len() < n {
            return Err(DecodeError::Truncated { field });
        }
        let (head, rest) = self.buf.split_at(n);
        self.buf = rest;
        Ok(head)
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take::<1>(field)?[0])
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.take(field)?))
    }
    fn u32(&mut self, field: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.take(field)?))
    }
    fn u64(&mut self, field: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.take(field)?))
    }
    /// A 0/1 flag.
    fn flag(&mut self, field: &'static str) -> Result<bool, DecodeError> {
        match self.u8(field)? {
            0 => Ok(false),
            1 => Ok(true),
            t => Err(invalid(field, format!("{t} is not 0 or 1"))),
        }
    }
    /// A finite `f64`.
    fn f64(&mut self, field: &'static str) -> Result<f64, DecodeError> {
        let v = f64::from_bits(self.u64(field)?);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(invalid(field, format!("{v} is not finite")))
        }
    }
    fn vec3(&mut self, field: &'static str) -> Result<Vec3, DecodeError> {
        Ok(Vec3::new(
            self.f64(field)?,
            self.f64(field)?,
            self.f64(field)?,
        ))
    }
    fn xyzw(&mut self, field: &'static str) -> Result<[f64; 4], DecodeError> {
        Ok([
            self.f64(field)?,
            self.f64(field)?,
            self.f64(field)?,
            self.f64(field)?,
        ])
    }
}

/// Decodes the state record stored under `key`, checking it (see the module
/// docs).
pub fn decode(key: &str, bytes: &[u8]) -> Result<Record, DecodeError> {
    let Some((body, crc)) = bytes.split_last_chunk::<4>() else {
        return Err(DecodeError::Truncated { field: "checksum" });
    };
    let stored = u32::from_le_bytes(*crc);
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(DecodeError::Checksum { stored, computed });
    }
    let mut r = Reader { buf: body };
    let found = r.u16("version")?;
    if found != FORMAT_VERSION && found != FORMAT_VERSION_V2 {
        return Err(DecodeError::UnknownVersion {
            found,
            supported: FORMAT_VERSION,
        });
    }
    let rec = decode_body(key, &mut r, found)?;
    if !r.buf.is_empty() {
        return Err(DecodeError::TrailingBytes { count: r.buf.len() });
    }
    Ok(rec)
}

/// The v3 config fields; version 2 records are gyro streams with the defaults.
struct Estimation {
    initial_attitude_present: bool,
    estimator: EstimatorKind,
    gyro_bias: Vec3,
    estimate_bias: bool,
    rate_sample: RateSample,
}

fn decode_estimation(r: &mut Reader<'_>, version: u16) -> Result<Estimation, DecodeError> {
    if version == FORMAT_VERSION_V2 {
        return Ok(Estimation {
            initial_attitude_present: true,
            estimator: EstimatorKind::Gyro,
            gyro_bias: Vec3::zeros(),
            estimate_bias: false,
            rate_sample: RateSample::Instant,
        });
    }
    Ok(Estimation {
        initial_attitude_present: r.flag("config.initial_attitude present")?,
        estimator: match r.u8("config.estimator")? {
            0 => EstimatorKind::Gyro,
            1 => EstimatorKind::Imu,
            2 => EstimatorKind::Marg,
            t => return Err(invalid("config.estimator", format!("unknown tag {t}"))),
        },
        gyro_bias: r.vec3("config.gyro_bias")?,
        estimate_bias: r.flag("config.estimate_bias")?,
        rate_sample: match r.u8("config.rate_sample")? {
            0 => RateSample::Instant,
            1 => RateSample::Mean,
            t => return Err(invalid("config.rate_sample", format!("unknown tag {t}"))),
        },
    })
}

fn decode_filter(r: &mut Reader<'_>, version: u16) -> Result<Vec<f64>, DecodeError> {
    if version == FORMAT_VERSION_V2 {
        return Ok(Vec::new());
    }
    let n = r.u32("estimator.filter")? as usize;
    if n > MAX_FILTER_LEN {
        return Err(invalid(
            "estimator.filter",
            format!("{n} numbers, at most {MAX_FILTER_LEN}"),
        ));
    }
    // Checked against the bytes left before allocating.
    if r.buf.len() < 8 * n {
        return Err(DecodeError::Truncated {
            field: "estimator.filter",
        });
    }
    (0..n)
        .map(|_| Ok(f64::from_bits(r.u64("estimator.filter")?)))
        .collect()
}

fn decode_body(key: &str, r: &mut Reader<'_>, version: u16) -> Result<Record, DecodeError> {
    let id_len = usize::from(r.u16("id length")?);
    let id =
        std::str::from_utf8(r.bytes(id_len, "id")?).map_err(|e| invalid("id", e.to_string()))?;
    StreamId::parse(id).map_err(|e| invalid("id", e.to_string()))?;
    if id != key {
        return Err(invalid(
            "id",
            format!("{id:?} differs from its key {key:?}"),
        ));
    }
    let shm_key = r.u64("shm_key")?;
    let epoch = r.u64("epoch")?;

    let initial_attitude = r.xyzw("config.initial_attitude")?;
    let gyro_frame = match r.u8("config.gyro_frame")? {
        0 => GyroFrame::Body,
        1 => GyroFrame::World,
        t => return Err(invalid("config.gyro_frame", format!("unknown tag {t}"))),
    };
    let integrator = match r.u8("config.integrator")? {
        0 => Integrator::Euler,
        1 => Integrator::Exp,
        2 => Integrator::Coning,
        t => return Err(invalid("config.integrator", format!("unknown tag {t}"))),
    };
    let max_rate = r.f64("config.max_rate")?;
    let max_gap_s = r.f64("config.max_gap_s")?;
    let history_s = r.f64("config.history_s")?;
    let body = Body {
        mass_kg: r.f64("config.body.mass")?,
        point_m: r.vec3("config.body.point")?,
        point_velocity_mps: r.vec3("config.body.point_velocity")?,
    };
    let est = decode_estimation(r, version)?;
    if !est.initial_attitude_present && initial_attitude != [0.0; 4] {
        return Err(invalid("config.initial_attitude", "absent but not zero"));
    }
    let initial_attitude = est.initial_attitude_present.then_some(initial_attitude);
    let config = StreamConfig {
        initial_attitude: initial_attitude.map(from_xyzw),
        gyro_frame,
        integrator,
        max_rate,
        max_gap_s,
        history_s,
        body,
        estimator: est.estimator,
        gyro_bias: est.gyro_bias,
        estimate_bias: est.estimate_bias,
        rate_sample: est.rate_sample,
    };
    // Validation as a check only: the stored values are kept bit for bit
    // (validating normalises the attitude, which could move its last bits).
    let checked = StreamConfig::validate(&RawStreamConfig {
        initial_attitude,
        gyro_frame: Some(gyro_frame),
        integrator: Some(integrator),
        max_rate: Some(max_rate),
        max_gap_s: Some(max_gap_s),
        history_s: Some(history_s),
        body: Some(RawBody {
            mass: Some(body.mass_kg),
            point: Some(body.point_m.into()),
            point_velocity: Some(body.point_velocity_mps.into()),
        }),
        estimator: Some(est.estimator),
        gyro_bias: Some(est.gyro_bias.into()),
        estimate_bias: Some(est.estimate_bias),
        rate_sample: Some(est.rate_sample),
    })
    .map_err(|e| invalid("config", e.to_string()))?;
    if checked.initial_attitude.is_none() != initial_attitude.is_none() {
        // A gyro stream always has one (validation fills in the identity).
        return Err(invalid(
            "config.initial_attitude",
            "a gyro stream must have one",
        ));
    }

    let q = from_xyzw(r.xyzw("propagator.q")?);
    let len = r.u8("propagator.len")?;
    if len > 3 {
        return Err(invalid("propagator.len", format!("{len} > 3")));
    }
    let mut knots = [Knot {
        t_ns: 0,
        rate: Vec3::zeros(),
    }; 3];
    for k in &mut knots {
        k.t_ns = r.u64("propagator.knots")?;
        k.rate = r.vec3("propagator.knots")?;
    }
    if knots[..usize::from(len)]
        .windows(2)
        .any(|w| w[1].t_ns <= w[0].t_ns)
    {
        return Err(invalid(
            "propagator.knots",
            "times do not strictly increase",
        ));
    }
    let propagator = PropagatorState { q, knots, len };
    let estimator = EstimatorState {
        propagator,
        filter: decode_filter(r, version)?,
    };

    let mut counters = Counters {
        accepted: r.u64("counters.accepted")?,
        gaps: r.u64("counters.gaps")?,
        ..Counters::default()
    };
    let n = usize::from(r.u8("counters.rejected")?);
    if n > counters.rejected.len() {
        return Err(invalid(
            "counters.rejected",
            format!("{n} reasons, this build knows {}", counters.rejected.len()),
        ));
    }
    for slot in &mut counters.rejected[..n] {
        *slot = r.u64("counters.rejected")?;
    }

    let count = r.u64("history count")?;
    let oldest_t_ns = r.u64("history oldest")?;
    let newest_t_ns = r.u64("history newest")?;
    let kept = match count {
        0 if oldest_t_ns == 0 && newest_t_ns == 0 => None,
        1 if oldest_t_ns == newest_t_ns => Some(1),
        n if n >= 2 && oldest_t_ns < newest_t_ns && n - 1 <= newest_t_ns - oldest_t_ns => Some(n),
        _ => {
            return Err(invalid(
                "history",
                format!("{count} entries cannot span {oldest_t_ns}..={newest_t_ns}"),
            ));
        }
    }
    .map(|count| Kept {
        count,
        oldest_t_ns,
        newest_t_ns,
    });

    Ok(Record {
        snapshot: StreamSnapshot {
            id: id.to_string(),
            shm_key,
            epoch,
            config,
            estimator,
            counters,
            history: Vec::new(),
        },
        kept,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> StreamSnapshot {
        StreamSnapshot {
            id: "imu-0".into(),
            shm_key: 0xdead_beef_0123_4567,
            epoch: 7,
            config: StreamConfig::default(),
            estimator: EstimatorState {
                filter: Vec::new(),
                propagator: PropagatorState {
                    q: from_xyzw([0.0, 0.0, 0.6, 0.8]),
                    knots: [
                        Knot {
                            t_ns: 10,
                            rate: Vec3::new(0.1, -0.2, 0.3),
                        },
                        Knot {
                            t_ns: 20,
                            rate: Vec3::new(-0.0, 1e-300, 5.0),
                        },
                        Knot {
                            t_ns: 0,
                            rate: Vec3::zeros(),
                        },
                    ],
                    len: 2,
                },
            },
            counters: Counters {
                accepted: 2,
                rejected: [1, 2, 3, 4, 5],
                gaps: 0,
            },
            history: vec![
                HistoryEntry {
                    t_ns: 10,
                    q: from_xyzw([0.0, 0.0, 0.0, 1.0]),
                    body_rate: Vec3::new(0.1, -0.2, 0.3),
                },
                HistoryEntry {
                    t_ns: 20,
                    q: from_xyzw([0.0, 0.0, 0.6, 0.8]),
                    body_rate: Vec3::new(-0.0, 1e-300, 5.0),
                },
            ],
        }
    }

    /// A `marg` stream with every v3 field away from its default and a filter
    /// state holding awkward numbers (a NaN payload, -0, subnormals).
    fn marg() -> StreamSnapshot {
        let mut s = sample();
        s.config = StreamConfig::validate(&RawStreamConfig {
            estimator: Some(EstimatorKind::Marg),
            gyro_bias: Some([0.01, -0.02, 1e-300]),
            estimate_bias: Some(false),
            rate_sample: Some(RateSample::Instant),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(s.config.initial_attitude, None);
        s.estimator.filter = vec![
            1.0,
            -0.0,
            f64::from_bits(0x7ff8_0000_dead_beef),
            5e-324,
            3.0,
        ];
        s
    }

    /// The same snapshot's record in the version 2 layout (the module docs'
    /// table without the v3 rows), as the previous build wrote it.
    fn encode_v2(snap: &StreamSnapshot) -> Vec<u8> {
        let v3 = encode(snap);
        let id = 2 + snap.id.len();
        let config_end = 2 + id + 8 + 8 + 4 * 8 + 2 + 3 * 8 + 7 * 8;
        let prop_end = config_end + 4 + 24 + 4 * 8 + 1 + 3 * 32;
        let mut body = Vec::new();
        body.extend_from_slice(&FORMAT_VERSION_V2.to_le_bytes());
        body.extend_from_slice(&v3[2..config_end]);
        body.extend_from_slice(&v3[config_end + 4 + 24..prop_end]);
        let filter = 4 + 8 * snap.estimator.filter.len();
        body.extend_from_slice(&v3[prop_end + filter..v3.len() - 4]);
        seal(body)
    }

    #[test]
    fn v3_fields_round_trip_bit_for_bit() {
        let s = marg();
        let b = encode(&s);
        assert_eq!(b.len(), encoded_len(&s));
        let d = decode("imu-0", &b).unwrap().with_history(rows(&s)).unwrap();
        assert_eq!(d.config, s.config);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&d.estimator.filter), bits(&s.estimator.filter));
        assert_eq!(d.estimator.propagator, s.estimator.propagator);
        assert_eq!(encode(&d), b, "bit-identical re-encoding");
    }

    #[test]
    fn version_2_records_read_as_gyro_streams() {
        let mut s = sample();
        s.config.initial_attitude = Some(from_xyzw([0.0, 0.6, 0.0, 0.8]));
        let v2 = encode_v2(&s);
        assert_eq!(v2.len(), encoded_len(&s) - 28 - 4);
        let d = decode("imu-0", &v2)
            .unwrap()
            .with_history(rows(&s))
            .unwrap();
        assert_eq!(d, s, "a v2 record is the gyro stream it was");
        assert_eq!(d.config.estimator, EstimatorKind::Gyro);
        assert_eq!(d.config.rate_sample, RateSample::Instant);
        assert!(!d.config.estimate_bias);
        assert!(d.estimator.filter.is_empty());
        // Re-written, it is a v3 record of the same stream.
        assert_eq!(
            decode("imu-0", &encode(&d)).unwrap().snapshot,
            decode("imu-0", &v2).unwrap().snapshot
        );
    }

    #[test]
    fn v3_checks() {
        let b = encode(&marg());
        let body = b[..b.len() - 4].to_vec();
        let config_end = 2 + 2 + 5 + 8 + 8 + 4 * 8 + 2 + 3 * 8 + 7 * 8;
        for (off, value, field) in [
            (config_end, 2u8, "config.initial_attitude present"),
            (config_end + 1, 3, "config.estimator"),
            (config_end + 2 + 24, 2, "config.estimate_bias"),
            (config_end + 3 + 24, 2, "config.rate_sample"),
        ] {
            let mut v = body.clone();
            v[off] = value;
            let e = decode("imu-0", &seal(v)).unwrap_err();
            assert!(
                matches!(e, DecodeError::Invalid { field: f, .. } if f == field),
                "{field}: {e}"
            );
        }
        // An absent attitude on a gyro stream is refused.
        let mut v = body.clone();
        v[config_end + 1] = 0;
        assert!(matches!(
            decode("imu-0", &seal(v)),
            Err(DecodeError::Invalid {
                field: "config.initial_attitude",
                ..
            })
        ));
        // A filter count beyond the bound or beyond the bytes.
        let filter_off = config_end + 4 + 24 + 4 * 8 + 1 + 3 * 32;
        for n in [MAX_FILTER_LEN as u32 + 1, 6, u32::MAX] {
            let mut v = body.clone();
            v[filter_off..filter_off + 4].copy_from_slice(&n.to_le_bytes());
            assert!(decode("imu-0", &seal(v)).is_err(), "filter count {n}");
        }
    }

    fn rows(s: &StreamSnapshot) -> Vec<HistoryEntry> {
        s.history
            .iter()
            .map(|e| decode_row(&s.id, e.t_ns, &encode_row(&s.id, e)).unwrap())
            .collect()
    }

    #[test]
    fn round_trip_is_exact_and_sized() {
        let s = sample();
        let b = encode(&s);
        assert_eq!(b.len(), encoded_len(&s));
        let rec = decode("imu-0", &b).unwrap();
        assert!(rec.snapshot.history.is_empty());
        assert_eq!(
            rec.kept,
            Some(Kept {
                count: 2,
                oldest_t_ns: 10,
                newest_t_ns: 20
            })
        );
        let d = rec.with_history(rows(&s)).unwrap();
        assert_eq!(d, s);
        assert_eq!(encode(&d), b, "bit-identical re-encoding");
        for (a, b) in d.history.iter().zip(&s.history) {
            assert_eq!(encode_row("imu-0", a), encode_row("imu-0", b));
        }
        // An empty history.
        let empty = StreamSnapshot {
            history: Vec::new(),
            ..s
        };
        let rec = decode("imu-0", &encode(&empty)).unwrap();
        assert_eq!(rec.kept, None);
        assert_eq!(rec.with_history(Vec::new()).unwrap(), empty);
    }

    #[test]
    fn every_truncation_and_every_bit_flip_is_an_error() {
        let b = encode(&sample());
        for n in 0..b.len() {
            assert!(decode("imu-0", &b[..n]).is_err(), "truncated to {n}");
        }
        for i in 0..b.len() {
            for bit in 0..8 {
                let mut c = b.clone();
                c[i] ^= 1 << bit;
                assert!(decode("imu-0", &c).is_err(), "byte {i} bit {bit}");
            }
        }
        let e = sample().history[1];
        let row = encode_row("imu-0", &e);
        assert_eq!(decode_row("imu-0", 20, &row), Ok(e));
        for n in 0..row.len() {
            assert!(
                decode_row("imu-0", 20, &row[..n]).is_err(),
                "row cut to {n}"
            );
        }
        let mut long = row.to_vec();
        long.push(0);
        assert_eq!(
            decode_row("imu-0", 20, &long),
            Err(DecodeError::TrailingBytes { count: 1 })
        );
        for i in 0..row.len() {
            for bit in 0..8 {
                let mut c = row;
                c[i] ^= 1 << bit;
                assert!(
                    decode_row("imu-0", 20, &c).is_err(),
                    "row byte {i} bit {bit}"
                );
            }
        }
        // The same bytes under another key (time or stream) are refused.
        assert!(matches!(
            decode_row("imu-0", 21, &row),
            Err(DecodeError::Checksum { .. })
        ));
        assert!(matches!(
            decode_row("imu-1", 20, &row),
            Err(DecodeError::Checksum { .. })
        ));
    }

    #[test]
    fn rows_must_be_exactly_the_kept_range() {
        let s = sample();
        let rec = || decode("imu-0", &encode(&s)).unwrap();
        let all = rows(&s);
        let bad = |v: Vec<HistoryEntry>| {
            assert!(matches!(
                rec().with_history(v),
                Err(DecodeError::Invalid {
                    field: "history",
                    ..
                })
            ));
        };
        bad(Vec::new());
        bad(all[..1].to_vec());
        bad(all[1..].to_vec());
        let mut extra = all.clone();
        extra.push(HistoryEntry { t_ns: 30, ..all[1] });
        bad(extra);
        let mut moved = all.clone();
        moved[0].t_ns = 11;
        bad(moved);
        let mut swapped = all.clone();
        swapped.swap(0, 1);
        bad(swapped);
        assert!(rec().with_history(all).is_ok());
    }

    /// Re-seals a body (everything but the CRC) with a correct CRC, to reach the
    /// checks behind the checksum.
    fn seal(mut body: Vec<u8>) -> Vec<u8> {
        let crc = crc32fast::hash(&body);
        body.extend_from_slice(&crc.to_le_bytes());
        body
    }

    #[test]
    fn checks_behind_the_checksum() {
        let b = encode(&sample());
        let body = b[..b.len() - 4].to_vec();

        let mut v = body.clone();
        v[0..2].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        assert_eq!(
            decode("imu-0", &seal(v)),
            Err(DecodeError::UnknownVersion {
                found: FORMAT_VERSION + 1,
                supported: FORMAT_VERSION
            })
        );

        assert!(matches!(
            decode("other", &b),
            Err(DecodeError::Invalid { field: "id", .. })
        ));

        let mut v = body.clone();
        v.push(0);
        assert_eq!(
            decode("imu-0", &seal(v)),
            Err(DecodeError::TrailingBytes { count: 1 })
        );

        // max_rate := NaN. Offset: version 2, id 2 + 5, shm_key 8, epoch 8,
        // attitude 32, frame 1, integrator 1.
        let off = 2 + 2 + 5 + 8 + 8 + 32 + 2;
        let mut v = body.clone();
        v[off..off + 8].copy_from_slice(&f64::NAN.to_bits().to_le_bytes());
        assert!(matches!(
            decode("imu-0", &seal(v)),
            Err(DecodeError::Invalid {
                field: "config.max_rate",
                ..
            })
        ));

        // max_rate := 0 (finite, but outside the configuration's range).
        let mut v = body.clone();
        v[off..off + 8].copy_from_slice(&0f64.to_bits().to_le_bytes());
        assert!(matches!(
            decode("imu-0", &seal(v)),
            Err(DecodeError::Invalid {
                field: "config",
                ..
            })
        ));

        // A kept range that its count cannot fill (u64::MAX entries in
        // 10..=20), and a count of 0 with times: errors.
        let count_off = body.len() - 3 * 8;
        for count in [u64::MAX, 0, 12] {
            let mut v = body.clone();
            v[count_off..count_off + 8].copy_from_slice(&count.to_le_bytes());
            assert!(
                matches!(
                    decode("imu-0", &seal(v)),
                    Err(DecodeError::Invalid {
                        field: "history",
                        ..
                    })
                ),
                "count {count}"
            );
        }
    }
}
