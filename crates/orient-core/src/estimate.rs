//! Orientation estimation (contract v1.1, "Estimation"): the gyro propagation
//! of [`crate::integrate`] plus gyro-bias estimation and, for `imu` and `marg`
//! streams, accelerometer (inclination) and magnetometer (heading) correction.
//!
//! This file fixes the API the engine and the adapters use. The `gyro`
//! estimator with no bias estimation is [`Propagator`] exactly (bit for bit:
//! the configured bias is subtracted from each rate, which is exact for a
//! zero bias).
//!
//! STATUS (skeleton, being filled in): `imu`/`marg` fusion, bias estimation,
//! rest detection and the covariance are not implemented yet; the skeleton
//! propagates the gyro only and reports no uncertainty.

use crate::integrate::{Propagator, PropagatorConfig, PropagatorState, StepError, StepOutcome};
use crate::quat::{Quat, Vec3};

/// Which sensors a stream fuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum EstimatorKind {
    /// Gyro only: the v1 propagation (optionally with bias estimation at rest).
    #[default]
    Gyro,
    /// Gyro + accelerometer: inclination corrected, heading integrated. World ENU.
    Imu,
    /// Gyro + accelerometer + magnetometer: the whole attitude, ENU, y to magnetic north.
    Marg,
}

/// What a gyro sample is (contract: `rate_sample`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum RateSample {
    /// The rate at the instant `t_k` (v1 semantics).
    #[default]
    Instant,
    /// The mean rate over `(t_{k−1}, t_k]`.
    Mean,
}

/// Static settings of an [`Estimator`] (validated by the engine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Which sensors are fused.
    pub kind: EstimatorKind,
    /// Integrator, gyro frame and gap of the propagation.
    pub propagator: PropagatorConfig,
    /// What a gyro sample is.
    pub rate_sample: RateSample,
    /// rad/s, subtracted from every rate (the start value when estimated).
    pub gyro_bias: Vec3,
    /// Whether the bias is estimated.
    pub estimate_bias: bool,
    /// The start attitude; `None`: `imu`/`marg` take it from the first
    /// accelerometer (and magnetometer) sample, `gyro` starts at the identity.
    pub initial_attitude: Option<Quat>,
}

/// One sample as the estimator takes it: time, gyro rate (rad/s, in the
/// configured gyro frame) and, optionally, specific force (m/s²) and magnetic
/// field (any unit, the same for the whole stream). All values finite
/// (validated by the engine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// ns, strictly increasing.
    pub t_ns: u64,
    /// rad/s.
    pub gyro: Vec3,
    /// m/s², body frame.
    pub acc: Option<Vec3>,
    /// Any unit, body frame.
    pub mag: Option<Vec3>,
}

/// What a reader gets besides the attitude (contract: the attitude document's
/// v1.1 fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateView {
    /// rad/s: the current bias estimate, or the configured value.
    pub gyro_bias: Vec3,
    /// rad/s: the largest standard deviation of the bias over the three axes;
    /// `None` when the bias is not estimated.
    pub gyro_bias_sigma: Option<f64>,
    /// Rest detected at the newest sample.
    pub rest: bool,
    /// `marg`: a magnetic disturbance detected now; otherwise false.
    pub mag_disturbed: bool,
    /// rad², row-major, world frame (rotation vector of `q_true ⊗ q⁻¹`);
    /// `None` where no uncertainty is kept. Symmetric positive semi-definite.
    pub orientation_covariance: Option<[f64; 9]>,
}

/// The complete dynamic state of an [`Estimator`], as plain data, so an
/// adapter can persist it and restore an estimator that continues bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorState {
    /// The gyro propagation's state (attitude and the last rate samples).
    pub propagator: PropagatorState,
    /// Everything else (bias, filters, covariance, rest detector), as numbers
    /// whose layout is this module's ([`Estimator::restore`] reads it back;
    /// an empty or foreign vector restores the start values). Integers and
    /// flags are stored exactly (integers < 2⁵³).
    pub filter: Vec<f64>,
}

/// Estimates one stream's attitude from its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimator {
    config: EstimatorConfig,
    prop: Propagator,
}

impl Estimator {
    /// A fresh estimator.
    #[must_use]
    pub fn new(config: EstimatorConfig) -> Self {
        let q0 = config
            .initial_attitude
            .unwrap_or_else(crate::quat::identity);
        Self {
            config,
            prop: Propagator::new(q0, config.propagator),
        }
    }

    /// Rebuilds an estimator from saved state (see [`EstimatorState`]).
    #[must_use]
    pub fn restore(config: EstimatorConfig, state: &EstimatorState) -> Self {
        Self {
            config,
            prop: Propagator::restore(config.propagator, state.propagator),
        }
    }

    /// The dynamic state, as plain data.
    #[must_use]
    pub fn state(&self) -> EstimatorState {
        EstimatorState {
            propagator: *self.prop.state(),
            filter: Vec::new(),
        }
    }

    /// The static settings.
    #[must_use]
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Checks that a sample at `t_ns` would be accepted, without changing anything.
    pub fn check(&self, t_ns: u64) -> Result<(), StepError> {
        self.prop.check(t_ns)
    }

    /// Applies one sample. On error nothing changes.
    pub fn step(&mut self, s: &ImuSample) -> Result<StepOutcome, StepError> {
        self.prop.step(s.t_ns, s.gyro - self.config.gyro_bias)
    }

    /// The attitude estimate (body → world), unit norm.
    #[must_use]
    pub fn attitude(&self) -> Quat {
        self.prop.attitude()
    }

    /// The newest sample's time.
    #[must_use]
    pub fn last_t_ns(&self) -> Option<u64> {
        self.prop.last_t_ns()
    }

    /// The bias-corrected body rate at the newest sample, body frame, rad/s.
    #[must_use]
    pub fn body_rate(&self) -> Vec3 {
        self.prop.body_rate()
    }

    /// Its derivative, rad/s².
    #[must_use]
    pub fn body_angular_acceleration(&self) -> Vec3 {
        self.prop.body_angular_acceleration()
    }

    /// Bias, rest, disturbance and covariance.
    #[must_use]
    pub fn view(&self) -> EstimateView {
        EstimateView {
            gyro_bias: self.config.gyro_bias,
            gyro_bias_sigma: None,
            rest: false,
            mag_disturbed: false,
            orientation_covariance: None,
        }
    }
}
