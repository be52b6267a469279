//! Conversions between the packed protobuf sample columns and plain samples
//! (`(t_ns, gyro)` pairs, or [`SampleJson`] with `acc` and `mag`), with the
//! shape and finiteness checks that need nothing but the bytes.

use std::fmt;

use thiserror::Error;

use crate::json::SampleJson;
use crate::{Vec3, pb};

/// One gyro sample as plain data: `(t_ns, [wx, wy, wz])`, ns and rad/s.
pub type Sample = (u64, Vec3);

/// A body whose arrays do not have the lengths the schema requires (HTTP 400).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum ShapeError {
    /// `SampleBatch.gyro` must hold exactly 3 values per `t_ns` entry.
    #[error(
        "gyro has {gyro} values but {t_ns} t_ns entries need exactly {} (x, y, z per sample)",
        3 * t_ns
    )]
    GyroLength {
        /// Number of `t_ns` entries (samples) in the batch.
        t_ns: usize,
        /// Number of `gyro` values in the batch.
        gyro: usize,
    },
    /// An optional per-sample column (`acc`, `mag`) does not match its index
    /// column: with no index, 0 or 3 values per sample; with one, 3 values per
    /// listed sample.
    #[error("{field} has {values} values but {expected} are needed ({rule})")]
    ColumnLength {
        /// `"acc"` or `"mag"`.
        field: &'static str,
        /// Values found.
        values: usize,
        /// Values required.
        expected: usize,
        /// The rule that applied, in words.
        rule: &'static str,
    },
    /// An index column (`acc_index`, `mag_index`) is not strictly increasing
    /// or names a sample past the batch's end.
    #[error(
        "{field}[{position}] = {value} must be greater than the previous entry and less than the {len} samples"
    )]
    BadIndex {
        /// `"acc_index"` or `"mag_index"`.
        field: &'static str,
        /// Position in the index column.
        position: usize,
        /// The entry.
        value: u32,
        /// Samples in the batch.
        len: usize,
    },
    /// A fixed-size repeated field (e.g. `Attitude.quaternion`) has the wrong length.
    #[error("{field} has {found} values, expected {expected}")]
    Length {
        /// The field, as named in `proto/orient.proto`.
        field: &'static str,
        /// The length the schema requires.
        expected: usize,
        /// The length found.
        found: usize,
    },
}

/// A number that is NaN or infinite where a finite one is required (HTTP 422).
///
/// JSON bodies cannot produce one through serde_json (it has no NaN/Infinity
/// literals and rejects out-of-range literals such as `1e999`; see the tests), but
/// protobuf doubles and shared-memory payloads can.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct NonFinite {
    /// Index of the offending sample within its batch, when the value is in a sample.
    pub index: Option<usize>,
    /// The offending field, e.g. `"gyro[1]"` or `"max_rate"`.
    pub field: &'static str,
}

impl NonFinite {
    /// A non-finite value in sample `index`, field `field`.
    pub fn in_sample(index: usize, field: &'static str) -> Self {
        Self {
            index: Some(index),
            field,
        }
    }

    /// A non-finite value in a field outside any sample (a config or body field).
    pub fn in_field(field: &'static str) -> Self {
        Self { index: None, field }
    }
}

impl fmt::Display for NonFinite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(i) = self.index {
            write!(f, "sample {i}: ")?;
        }
        write!(f, "{} is not a finite number", self.field)
    }
}

impl std::error::Error for NonFinite {}

const GYRO_FIELDS: [&str; 3] = ["gyro[0]", "gyro[1]", "gyro[2]"];

/// Checks an interleaved `x, y, z, x, y, z, ...` rate column for NaN and infinities;
/// the error names the first offending sample and component.
pub fn check_gyro_finite(gyro: &[f64]) -> Result<(), NonFinite> {
    match gyro.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(NonFinite::in_sample(i / 3, GYRO_FIELDS[i % 3])),
    }
}

/// Checks plain samples for NaN and infinities; the error names the first offender.
pub fn check_samples_finite(samples: &[Sample]) -> Result<(), NonFinite> {
    for (index, (_, gyro)) in samples.iter().enumerate() {
        if let Some(axis) = gyro.iter().position(|v| !v.is_finite()) {
            return Err(NonFinite::in_sample(index, GYRO_FIELDS[axis]));
        }
    }
    Ok(())
}

/// Checks samples with `acc`/`mag` for NaN and infinities; the error names the
/// first offending sample and member component (e.g. `"acc[2]"`).
pub fn check_json_finite(samples: &[SampleJson]) -> Result<(), NonFinite> {
    const NAMES: [(&str, [&str; 3]); 3] = [
        ("gyro", GYRO_FIELDS),
        ("acc", ["acc[0]", "acc[1]", "acc[2]"]),
        ("mag", ["mag[0]", "mag[1]", "mag[2]"]),
    ];
    for (index, s) in samples.iter().enumerate() {
        if let Some((member, axis)) = s.non_finite() {
            let names = NAMES
                .iter()
                .find(|(m, _)| *m == member)
                .map_or(GYRO_FIELDS, |n| n.1);
            return Err(NonFinite::in_sample(index, names[axis]));
        }
    }
    Ok(())
}

/// Which samples of a batch an optional column (`acc`, `mag`) covers.
enum Coverage<'a> {
    None,
    All,
    Listed(&'a [u32]),
}

/// Checks one optional column against its index column and the batch length.
fn coverage<'a>(
    field: &'static str,
    index_field: &'static str,
    values: &[f64],
    index: &'a [u32],
    len: usize,
) -> Result<Coverage<'a>, ShapeError> {
    if index.is_empty() {
        return match values.len() {
            0 => Ok(Coverage::None),
            n if Some(n) == len.checked_mul(3) => Ok(Coverage::All),
            n => Err(ShapeError::ColumnLength {
                field,
                values: n,
                expected: 3 * len,
                rule: "no index: none, or 3 per sample",
            }),
        };
    }
    let mut prev: Option<u32> = None;
    for (position, &value) in index.iter().enumerate() {
        if prev.is_some_and(|p| value <= p) || value as usize >= len {
            return Err(ShapeError::BadIndex {
                field: index_field,
                position,
                value,
                len,
            });
        }
        prev = Some(value);
    }
    if Some(values.len()) == index.len().checked_mul(3) {
        Ok(Coverage::Listed(index))
    } else {
        Err(ShapeError::ColumnLength {
            field,
            values: values.len(),
            expected: 3 * index.len(),
            rule: "3 per listed sample",
        })
    }
}

/// Spreads a checked optional column over the samples.
fn spread(
    out: &mut [SampleJson],
    values: &[f64],
    cov: &Coverage<'_>,
    slot: fn(&mut SampleJson) -> &mut Option<Vec3>,
) {
    let chunks = values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]);
    match cov {
        Coverage::None => {}
        Coverage::All => out
            .iter_mut()
            .zip(chunks)
            .for_each(|(s, v)| *slot(s) = Some(v)),
        Coverage::Listed(idx) => idx
            .iter()
            .zip(chunks)
            .for_each(|(&i, v)| *slot(&mut out[i as usize]) = Some(v)),
    }
}

/// Reads a protobuf batch's samples with their `acc` and `mag`, after checking
/// every column's shape (`ShapeError`: 400). Does not check finiteness or ordering.
pub fn json_from_pb(batch: &pb::SampleBatch) -> Result<Vec<SampleJson>, ShapeError> {
    let len = batch.t_ns.len();
    let acc = coverage("acc", "acc_index", &batch.acc, &batch.acc_index, len)?;
    let mag = coverage("mag", "mag_index", &batch.mag, &batch.mag_index, len)?;
    let mut out: Vec<SampleJson> = samples_iter(batch)?
        .map(|(t, g)| SampleJson::gyro(t, g))
        .collect();
    spread(&mut out, &batch.acc, &acc, |s| &mut s.acc);
    spread(&mut out, &batch.mag, &mag, |s| &mut s.mag);
    Ok(out)
}

/// Packs samples with optional `acc`/`mag` into the protobuf columns: a column
/// every sample has is written without an index, a partial one with its index.
pub fn json_to_pb(samples: &[SampleJson]) -> pb::SampleBatch {
    let mut b = samples_to_pb(&samples.iter().map(|s| (s.t_ns, s.gyro)).collect::<Vec<_>>());
    let column = |get: fn(&SampleJson) -> Option<Vec3>| {
        let (mut values, mut index) = (Vec::new(), Vec::new());
        for (i, s) in samples.iter().enumerate() {
            if let Some(v) = get(s) {
                values.extend_from_slice(&v);
                index.push(i as u32);
            }
        }
        if index.len() == samples.len() {
            index.clear();
        }
        (values, index)
    };
    (b.acc, b.acc_index) = column(|s| s.acc);
    (b.mag, b.mag_index) = column(|s| s.mag);
    b
}

fn check_shape(batch: &pb::SampleBatch) -> Result<(), ShapeError> {
    // `checked_mul` guards the (theoretical) overflow on 32-bit targets.
    if batch.t_ns.len().checked_mul(3) == Some(batch.gyro.len()) {
        Ok(())
    } else {
        Err(ShapeError::GyroLength {
            t_ns: batch.t_ns.len(),
            gyro: batch.gyro.len(),
        })
    }
}

/// Iterates a protobuf batch's samples in order without allocating, after checking
/// that `gyro` holds exactly 3 values per `t_ns` entry.
pub fn samples_iter(
    batch: &pb::SampleBatch,
) -> Result<impl ExactSizeIterator<Item = Sample> + '_, ShapeError> {
    check_shape(batch)?;
    Ok(batch
        .t_ns
        .iter()
        .zip(batch.gyro.chunks_exact(3))
        .map(|(&t, g)| (t, [g[0], g[1], g[2]])))
}

/// Collects a protobuf batch into plain samples; fails if `gyro` does not hold
/// exactly 3 values per `t_ns` entry. Does not check finiteness or ordering.
pub fn samples_from_pb(batch: &pb::SampleBatch) -> Result<Vec<Sample>, ShapeError> {
    Ok(samples_iter(batch)?.collect())
}

/// Packs plain samples into the protobuf columns.
pub fn samples_to_pb(samples: &[Sample]) -> pb::SampleBatch {
    let mut t_ns = Vec::with_capacity(samples.len());
    let mut gyro = Vec::with_capacity(3 * samples.len());
    for &(t, g) in samples {
        t_ns.push(t);
        gyro.extend_from_slice(&g);
    }
    pb::SampleBatch {
        t_ns,
        gyro,
        ..Default::default()
    }
}

impl pb::SampleBatch {
    /// Number of samples, i.e. of `t_ns` entries (whatever the `gyro` length).
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// Whether the batch has no `t_ns` entry.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    /// Checks the `gyro` column for NaN and infinities (see [`check_gyro_finite`]).
    pub fn all_finite(&self) -> Result<(), NonFinite> {
        check_gyro_finite(&self.gyro)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gyro_index_maps_to_sample_and_axis() {
        let gyro = [0.0, 1.0, 2.0, 3.0, f64::NAN, 5.0];
        assert_eq!(
            check_gyro_finite(&gyro),
            Err(NonFinite::in_sample(1, "gyro[1]"))
        );
        assert_eq!(check_gyro_finite(&gyro[..3]), Ok(()));
    }

    #[test]
    fn non_finite_messages_name_the_place() {
        assert_eq!(
            NonFinite::in_sample(4, "gyro[2]").to_string(),
            "sample 4: gyro[2] is not a finite number"
        );
        assert_eq!(
            NonFinite::in_field("max_rate").to_string(),
            "max_rate is not a finite number"
        );
    }
}
