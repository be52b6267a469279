//! Conversions between the packed protobuf sample columns and plain `(t_ns, gyro)`
//! samples, with the shape and finiteness checks that need nothing but the bytes.

use std::fmt;

use thiserror::Error;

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
    pb::SampleBatch { t_ns, gyro }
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
