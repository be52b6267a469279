//! The attitude error covariance (contract: `orientation_covariance`): the
//! rotation vector of `q_true ⊗ q⁻¹` about the world axes, kept as an
//! inclination variance (world x and y) and a heading variance (world z).
//!
//! Each variance follows the error of the filter it belongs to:
//! - between corrections the error grows by the gyro's white noise and,
//!   fully correlated, by the drift rate `d` (the bias uncertainty projected
//!   into the world, plus the gyro's scale-factor error times the rate):
//!   `σ ← σ + d dt` — a drift adds up linearly in time, not as a random walk;
//! - a correction with gain `k` (the fraction of the error it removes each
//!   sample) pulls the variance towards the error its measurement leaves,
//!   `T = floor² + (τ d)² (+ the linear-acceleration term for inclination)`:
//!   `P ← (1−k)² P + (1 − (1−k)²) T` — the steady state of a first-order
//!   filter whose input error is correlated over more than its time constant
//!   `τ` (so it passes through), plus the drift it lags behind by `τ d`.
//!
//! The linear-acceleration term is the low-passed deviation of the
//! low-passed specific force's norm from the accelerometer's own gravity,
//! learnt over [`ACC_NORM_TAU_S`](super::params::ACC_NORM_TAU_S) (a sensor
//! that reads 9.70 m/s² at rest is not accelerating at 0.11 m/s²; a
//! sustained acceleration over a minute would pass for gravity).

use super::params::{
    GYRO_NOISE, GYRO_SCALE_ERR, HEADING_FLOOR, INCL_FLOOR, INCL_PER_LIN_ACC, TAU_ACC_S, TAU_MAG_S,
    VAR_MAX,
};
use super::persist::Reader;
use crate::quat::Vec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Covariance {
    /// Inclination variance per world axis x, y (rad²).
    pub incl: f64,
    /// Heading variance, world z (rad²).
    pub heading: f64,
    /// Low-passed `| |a| − g |` (m/s²): the linear-acceleration proxy.
    pub lin_acc: f64,
    /// `g` there: the accelerometer's own gravity, learnt (m/s²; 0 before
    /// the first sample).
    pub gravity: f64,
}

/// Per-interval inputs of [`Covariance::step`].
pub(crate) struct CovStep {
    pub dt: f64,
    /// The diagonal of the bias covariance rotated into the world ((rad/s)²).
    pub bias_world: Vec3,
    /// The body's rotation rate (rad/s).
    pub rate: f64,
    /// The inclination correction's gain this sample, if any.
    pub k_incl: Option<f64>,
    /// The heading correction's gain this sample, if any.
    pub k_heading: Option<f64>,
}

fn clamp(v: f64) -> f64 {
    if v.is_finite() {
        v.clamp(0.0, VAR_MAX)
    } else {
        VAR_MAX
    }
}

fn drift(p: f64, d: f64, dt: f64, white: f64) -> f64 {
    let s = p.sqrt() + d * dt;
    s * s + white
}

fn correct(p: f64, k: f64, target: f64) -> f64 {
    let r = (1.0 - k) * (1.0 - k);
    r * p + (1.0 - r) * target
}

impl Covariance {
    pub(crate) fn new(incl: f64, heading: f64) -> Self {
        Self {
            incl,
            heading,
            lin_acc: 0.0,
            gravity: 0.0,
        }
    }

    /// Feeds the linear-acceleration proxy one norm of the low-passed
    /// specific force; `k` its gain, `k_norm` the gravity's.
    pub(crate) fn observe_acc(&mut self, acc_norm: f64, k: f64, k_norm: f64) {
        if !acc_norm.is_finite() {
            return;
        }
        if self.gravity == 0.0 {
            self.gravity = acc_norm;
        } else {
            self.gravity += k_norm * (acc_norm - self.gravity);
        }
        let dev = (acc_norm - self.gravity).abs();
        self.lin_acc += k * (dev - self.lin_acc);
    }

    pub(crate) fn step(&mut self, s: &CovStep) {
        let scale = GYRO_SCALE_ERR * s.rate;
        let scale2 = scale * scale;
        let d_xy = (0.5 * (s.bias_world.x + s.bias_world.y) + 0.5 * scale2)
            .max(0.0)
            .sqrt();
        let d_z = (s.bias_world.z + 0.5 * scale2).max(0.0).sqrt();
        let white = GYRO_NOISE * GYRO_NOISE * s.dt;
        let incl = drift(self.incl, d_xy, s.dt, white);
        self.incl = clamp(match s.k_incl {
            Some(k) => {
                let lin = INCL_PER_LIN_ACC * self.lin_acc;
                let t = INCL_FLOOR * INCL_FLOOR + (TAU_ACC_S * d_xy).powi(2) + lin * lin;
                correct(incl, k, t)
            }
            None => incl,
        });
        let heading = drift(self.heading, d_z, s.dt, white);
        self.heading = clamp(match s.k_heading {
            Some(k) => {
                let t = HEADING_FLOOR * HEADING_FLOOR + (TAU_MAG_S * d_z).powi(2);
                correct(heading, k, t)
            }
            None => heading,
        });
    }

    /// Row-major 3×3, world frame.
    pub(crate) fn matrix(&self) -> [f64; 9] {
        let (i, h) = (self.incl, self.heading);
        [i, 0.0, 0.0, 0.0, i, 0.0, 0.0, 0.0, h]
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        w.extend_from_slice(&[self.incl, self.heading, self.lin_acc]);
    }

    pub(crate) fn load(r: &mut Reader<'_>) -> Option<Self> {
        Some(Self {
            incl: r.f64()?,
            heading: r.f64()?,
            lin_acc: r.f64()?,
            // Saved at the end of the filter's layout (see `Filter::load`).
            gravity: 0.0,
        })
    }
}
