//! Stream configuration in two stages: [`RawStreamConfig`] as the user wrote it
//! (every field optional) and [`StreamConfig`], validated, with defaults filled
//! in, whose fields cannot hold a bad value.

use crate::error::ConfigError;
use orient_core::quat::{Quat, Vec3, from_xyzw, normalize, to_xyzw};
use orient_core::{EstimatorKind, GyroFrame, Integrator, RateSample};

/// The largest `max_rate` accepted, rad/s (≈ 1,600 turns per second: beyond
/// any MEMS gyro's range, and small enough that `max_rate · max_gap_s` stays
/// a sane rotation per step).
pub const MAX_RATE_LIMIT: f64 = 1.0e4;
/// The longest `history_s` accepted, s. Memory per stream grows with
/// `history_s × sample rate` (64 bytes a sample): see ARCHITECTURE.md.
pub const MAX_HISTORY_S: f64 = 3600.0;
/// The longest `max_gap_s` accepted, s (one day).
pub const MAX_GAP_LIMIT_S: f64 = 86_400.0;
/// The largest `gyro_bias` component accepted, rad/s (≈ 570 °/s: far beyond
/// any gyro's bias; a larger value is a unit mistake, not a bias).
pub const MAX_GYRO_BIAS: f64 = 10.0;

/// The largest body mass accepted, kg (a large ship is 1e8 kg). With the
/// bounds below and `max_rate` ≤ 1e4 rad/s, every fictitious force stays
/// below about 1e40 N, far from f64's 1.8e308 (without bounds, `mass` and
/// `point` of 1e300 made the forces infinite and their JSON `null`).
pub const MAX_BODY_MASS_KG: f64 = 1.0e12;
/// The largest |component| of the body's point accepted, m (Earth's radius
/// is 6.4e6 m).
pub const MAX_BODY_POINT_M: f64 = 1.0e7;
/// The largest |component| of the point's velocity accepted, m/s (light is
/// 3e8 m/s).
pub const MAX_BODY_VELOCITY_MPS: f64 = 1.0e8;

/// The body's point of interest, as the user wrote it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawBody {
    /// kg.
    pub mass: Option<f64>,
    /// Body coordinates, m.
    pub point: Option<[f64; 3]>,
    /// Velocity relative to the body, body coordinates, m/s.
    pub point_velocity: Option<[f64; 3]>,
}

/// A stream's configuration as the user wrote it (`PUT /v1/streams/{id}`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawStreamConfig {
    /// `[x, y, z, w]`, normalised on validation.
    pub initial_attitude: Option<[f64; 4]>,
    /// Frame of the gyro rate (default body).
    pub gyro_frame: Option<GyroFrame>,
    /// Integrator (default coning).
    pub integrator: Option<Integrator>,
    /// rad/s (default 100).
    pub max_rate: Option<f64>,
    /// s (default 1).
    pub max_gap_s: Option<f64>,
    /// s (default 10).
    pub history_s: Option<f64>,
    /// Body parameters (defaults: 1 kg at the origin, at rest).
    pub body: Option<RawBody>,
    /// Which sensors are fused (default gyro).
    pub estimator: Option<EstimatorKind>,
    /// rad/s, subtracted from every rate (default zero).
    pub gyro_bias: Option<[f64; 3]>,
    /// Whether the bias is estimated (default: false for gyro, true for imu/marg).
    pub estimate_bias: Option<bool>,
    /// What a gyro sample is (default: instant for gyro, mean for imu/marg).
    pub rate_sample: Option<RateSample>,
}

/// Validated body parameters: finite, mass ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// kg, finite and ≥ 0.
    pub mass_kg: f64,
    /// Body coordinates, m, finite.
    pub point_m: Vec3,
    /// Velocity relative to the body, m/s, finite.
    pub point_velocity_mps: Vec3,
}

impl Default for Body {
    fn default() -> Self {
        Self {
            mass_kg: 1.0,
            point_m: Vec3::zeros(),
            point_velocity_mps: Vec3::zeros(),
        }
    }
}

impl Body {
    /// Applies a patch (any subset of fields) to a copy of `self`, validated.
    pub fn patched(&self, p: &RawBody) -> Result<Self, ConfigError> {
        let mass_kg = match p.mass {
            None => self.mass_kg,
            Some(m) if (0.0..=MAX_BODY_MASS_KG).contains(&m) => m,
            Some(m) => {
                return Err(ConfigError::OutOfRange {
                    field: "body.mass",
                    value: m,
                    allowed: ">= 0 and <= 1e12 kg",
                });
            }
        };
        Ok(Self {
            mass_kg,
            point_m: bounded_vec(
                "body.point",
                p.point,
                MAX_BODY_POINT_M,
                "each |component| <= 1e7 m",
            )?
            .unwrap_or(self.point_m),
            point_velocity_mps: bounded_vec(
                "body.point_velocity",
                p.point_velocity,
                MAX_BODY_VELOCITY_MPS,
                "each |component| <= 1e8 m/s",
            )?
            .unwrap_or(self.point_velocity_mps),
        })
    }
}

/// A finite vector whose components are within `±max`.
fn bounded_vec(
    field: &'static str,
    v: Option<[f64; 3]>,
    max: f64,
    allowed: &'static str,
) -> Result<Option<Vec3>, ConfigError> {
    match v {
        None => Ok(None),
        Some(value) if !value.iter().all(|x| x.is_finite()) => {
            Err(ConfigError::NonFiniteVector { field, value })
        }
        Some(a) => match a.iter().find(|x| x.abs() > max) {
            Some(&value) => Err(ConfigError::OutOfRange {
                field,
                value,
                allowed,
            }),
            None => Ok(Some(Vec3::from(a))),
        },
    }
}

/// A validated stream configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamConfig {
    /// Unit quaternion the stream starts (and restarts on replace) at. Always
    /// set for a `gyro` stream (identity by default); `None` for an `imu` or
    /// `marg` stream given none: it takes its first attitude from its first
    /// accelerometer (and magnetometer) sample.
    pub initial_attitude: Option<Quat>,
    /// Frame of the gyro rate.
    pub gyro_frame: GyroFrame,
    /// Integrator.
    pub integrator: Integrator,
    /// rad/s, in (0, [`MAX_RATE_LIMIT`]]; a sample with a larger |rate| is rejected.
    pub max_rate: f64,
    /// s, in (0, one day]; a longer interval is a gap.
    pub max_gap_s: f64,
    /// s, in [0, [`MAX_HISTORY_S`]]; how far back time queries reach.
    pub history_s: f64,
    /// Body parameters for the fictitious forces.
    pub body: Body,
    /// Which sensors are fused.
    pub estimator: EstimatorKind,
    /// rad/s, each component finite and within ±[`MAX_GYRO_BIAS`]; subtracted
    /// from every rate (the start value when estimated).
    pub gyro_bias: Vec3,
    /// Whether the bias is estimated.
    pub estimate_bias: bool,
    /// What a gyro sample is.
    pub rate_sample: RateSample,
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            initial_attitude: Some(orient_core::quat::identity()),
            gyro_frame: GyroFrame::Body,
            integrator: Integrator::Coning,
            max_rate: 100.0,
            max_gap_s: 1.0,
            history_s: 10.0,
            body: Body::default(),
            estimator: EstimatorKind::Gyro,
            gyro_bias: Vec3::zeros(),
            estimate_bias: false,
            rate_sample: RateSample::Instant,
        }
    }
}

/// The defaults that depend on the estimator (contract v1.1): `gyro` streams
/// keep the v1 semantics; `imu` and `marg` estimate the bias and read rates as
/// interval means.
fn estimator_defaults(kind: EstimatorKind) -> (bool, RateSample) {
    match kind {
        EstimatorKind::Gyro => (false, RateSample::Instant),
        EstimatorKind::Imu | EstimatorKind::Marg => (true, RateSample::Mean),
    }
}

fn gyro_bias(v: Option<[f64; 3]>) -> Result<Vec3, ConfigError> {
    Ok(bounded_vec(
        "gyro_bias",
        v,
        MAX_GYRO_BIAS,
        "each component within +-10 rad/s",
    )?
    .unwrap_or_else(Vec3::zeros))
}

fn in_range(
    field: &'static str,
    v: Option<f64>,
    default: f64,
    ok: impl Fn(f64) -> bool,
    allowed: &'static str,
) -> Result<f64, ConfigError> {
    match v {
        None => Ok(default),
        Some(x) if x.is_finite() && ok(x) => Ok(x),
        Some(value) => Err(ConfigError::OutOfRange {
            field,
            value,
            allowed,
        }),
    }
}

impl StreamConfig {
    /// Validates a raw configuration, filling in defaults.
    pub fn validate(raw: &RawStreamConfig) -> Result<Self, ConfigError> {
        let d = Self::default();
        let estimator = raw.estimator.unwrap_or(d.estimator);
        let (estimate_bias, rate_sample) = estimator_defaults(estimator);
        let initial_attitude = match raw.initial_attitude {
            None if estimator == EstimatorKind::Gyro => d.initial_attitude,
            None => None,
            Some(a) if !a.iter().all(|x| x.is_finite()) => {
                return Err(ConfigError::InvalidAttitude {
                    value: a,
                    reason: "is not finite",
                });
            }
            Some(a) => Some(
                normalize(&from_xyzw(a)).ok_or(ConfigError::InvalidAttitude {
                    value: a,
                    reason: "is zero",
                })?,
            ),
        };
        Ok(Self {
            initial_attitude,
            gyro_frame: raw.gyro_frame.unwrap_or(d.gyro_frame),
            integrator: raw.integrator.unwrap_or(d.integrator),
            max_rate: in_range(
                "max_rate",
                raw.max_rate,
                d.max_rate,
                |x| x > 0.0 && x <= MAX_RATE_LIMIT,
                "> 0 and <= 10000 rad/s",
            )?,
            max_gap_s: in_range(
                "max_gap_s",
                raw.max_gap_s,
                d.max_gap_s,
                |x| x > 0.0 && x <= MAX_GAP_LIMIT_S,
                "> 0 and <= 86400 s",
            )?,
            history_s: in_range(
                "history_s",
                raw.history_s,
                d.history_s,
                |x| (0.0..=MAX_HISTORY_S).contains(&x),
                ">= 0 and <= 3600 s",
            )?,
            body: d.body.patched(&raw.body.unwrap_or_default())?,
            estimator,
            gyro_bias: gyro_bias(raw.gyro_bias)?,
            estimate_bias: raw.estimate_bias.unwrap_or(estimate_bias),
            rate_sample: raw.rate_sample.unwrap_or(rate_sample),
        })
    }

    /// `max_gap_s` in ns (rounded down).
    #[must_use]
    pub fn max_gap_ns(&self) -> u64 {
        (self.max_gap_s * 1e9) as u64
    }

    /// `history_s` in ns (rounded down).
    #[must_use]
    pub fn history_ns(&self) -> u64 {
        (self.history_s * 1e9) as u64
    }

    /// The initial attitude as `[x, y, z, w]` (`None`: from the first
    /// accelerometer/magnetometer sample).
    #[must_use]
    pub fn initial_attitude_xyzw(&self) -> Option<[f64; 4]> {
        self.initial_attitude.as_ref().map(to_xyzw)
    }

    /// The estimator's settings for this configuration.
    #[must_use]
    pub fn estimator_config(&self) -> orient_core::EstimatorConfig {
        orient_core::EstimatorConfig {
            kind: self.estimator,
            propagator: orient_core::integrate::PropagatorConfig {
                integrator: self.integrator,
                frame: self.gyro_frame,
                max_gap_ns: self.max_gap_ns(),
            },
            rate_sample: self.rate_sample,
            gyro_bias: self.gyro_bias,
            estimate_bias: self.estimate_bias,
            initial_attitude: self.initial_attitude,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_normalisation() {
        let c = StreamConfig::validate(&RawStreamConfig::default()).unwrap();
        assert_eq!(c, StreamConfig::default());
        let c = StreamConfig::validate(&RawStreamConfig {
            initial_attitude: Some([0.0, 0.0, 0.0, 2.0]),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(c.initial_attitude_xyzw(), Some([0.0, 0.0, 0.0, 1.0]));
    }

    #[test]
    fn estimator_defaults_follow_the_kind() {
        let of = |estimator| {
            StreamConfig::validate(&RawStreamConfig {
                estimator: Some(estimator),
                ..Default::default()
            })
            .unwrap()
        };
        let g = of(EstimatorKind::Gyro);
        assert_eq!(
            (g.estimate_bias, g.rate_sample),
            (false, RateSample::Instant)
        );
        assert_eq!(g.initial_attitude, Some(orient_core::quat::identity()));
        for kind in [EstimatorKind::Imu, EstimatorKind::Marg] {
            let c = of(kind);
            assert_eq!((c.estimate_bias, c.rate_sample), (true, RateSample::Mean));
            assert_eq!(
                c.initial_attitude, None,
                "{kind:?} takes it from the sensors"
            );
        }
        let c = StreamConfig::validate(&RawStreamConfig {
            estimator: Some(EstimatorKind::Marg),
            estimate_bias: Some(false),
            rate_sample: Some(RateSample::Instant),
            gyro_bias: Some([0.01, -0.02, 0.03]),
            initial_attitude: Some([0.0, 0.0, 0.0, 3.0]),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(
            (c.estimate_bias, c.rate_sample),
            (false, RateSample::Instant)
        );
        assert_eq!(c.gyro_bias, Vec3::new(0.01, -0.02, 0.03));
        assert_eq!(c.initial_attitude_xyzw(), Some([0.0, 0.0, 0.0, 1.0]));
        let e = c.estimator_config();
        assert_eq!(
            (e.kind, e.gyro_bias, e.estimate_bias),
            (EstimatorKind::Marg, c.gyro_bias, false)
        );
    }

    #[test]
    fn gyro_bias_errors_name_the_field() {
        let bad = |b: [f64; 3]| {
            StreamConfig::validate(&RawStreamConfig {
                gyro_bias: Some(b),
                ..Default::default()
            })
            .unwrap_err()
        };
        assert!(matches!(
            bad([0.0, f64::NAN, 0.0]),
            ConfigError::NonFiniteVector {
                field: "gyro_bias",
                ..
            }
        ));
        assert_eq!(
            bad([0.0, 0.0, -11.0]),
            ConfigError::OutOfRange {
                field: "gyro_bias",
                value: -11.0,
                allowed: "each component within +-10 rad/s"
            }
        );
    }

    #[test]
    fn rejections() {
        let bad = [
            RawStreamConfig {
                initial_attitude: Some([0.0; 4]),
                ..Default::default()
            },
            RawStreamConfig {
                initial_attitude: Some([f64::NAN, 0.0, 0.0, 1.0]),
                ..Default::default()
            },
            RawStreamConfig {
                max_rate: Some(0.0),
                ..Default::default()
            },
            RawStreamConfig {
                max_rate: Some(f64::INFINITY),
                ..Default::default()
            },
            RawStreamConfig {
                max_gap_s: Some(-1.0),
                ..Default::default()
            },
            RawStreamConfig {
                history_s: Some(1e9),
                ..Default::default()
            },
            RawStreamConfig {
                body: Some(RawBody {
                    mass: Some(-1.0),
                    ..Default::default()
                }),
                ..Default::default()
            },
            RawStreamConfig {
                body: Some(RawBody {
                    point: Some([0.0, f64::NAN, 0.0]),
                    ..Default::default()
                }),
                ..Default::default()
            },
        ];
        for raw in bad {
            assert!(StreamConfig::validate(&raw).is_err(), "{raw:?}");
        }
    }
}
