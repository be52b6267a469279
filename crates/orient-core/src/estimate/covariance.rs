//! The attitude error covariance (contract: `orientation_covariance`): the
//! rotation vector of `q_true ⊗ q⁻¹` about the world axes, kept as an
//! inclination variance (world x and y) and a heading variance (world z).
//!
//! Each variance follows the error of the filter it belongs to:
//! - between corrections the error grows by the gyro's white noise and,
//!   fully correlated, by the drift rate `d` (the bias uncertainty projected
//!   into the world, plus the rate-proportional errors that do not cancel
//!   when a rotation reverses, [`GYRO_RATE_ERR`] times the rate):
//!   `σ ← σ + d dt` — a drift adds up linearly in time, not as a random walk;
//! - a correction with gain `k` (the fraction of the error it removes each
//!   sample) pulls the variance towards the error its measurement leaves,
//!   `T = floor² + (τ d)² (+ the linear-acceleration term for inclination)`:
//!   `P ← (1−k)² P + (1 − (1−k)²) T` — the steady state of a first-order
//!   filter whose input error is correlated over more than its time constant
//!   `τ` (so it passes through), plus the drift it lags behind by `τ d`.
//!
//! A gyro scale-factor error is a constant of the sensor, so its error is
//! not a drift in time: it is the error of each axis's *signed* rotation.
//! With `s_i` the error of body axis `i` (independent, [`GYRO_SCALE_SIGMA`]
//! each), the attitude error it causes is `Σ s_i v_i` with the world vector
//! `v_i = ∫ ω_i R e_i dt` (`R` body → world): turning back undoes it, and
//! turning one way (a vehicle circling, a rig spinning) adds it up. Each
//! correction removes its fraction `k` of the error, so of `v_i` too (the
//! inclination's of x and y, the heading's of z). The variances reported add
//! `σ_s² Σ v_iz²` to the heading and `σ_s² Σ (v_ix² + v_iy²) / 2` to each
//! inclination axis; with no heading correction (`imu`) the heading's part
//! grows with the net rotation about the vertical, whatever the time.
//!
//! The linear-acceleration term is the low-passed deviation of the
//! low-passed specific force's norm from the accelerometer's own gravity,
//! learnt over [`ACC_NORM_TAU_S`](super::params::ACC_NORM_TAU_S) (a sensor
//! that reads 9.70 m/s² at rest is not accelerating at 0.11 m/s²; a
//! sustained acceleration over a minute would pass for gravity).

use super::params::{
    GYRO_NOISE, GYRO_RATE_ERR, GYRO_SCALE_SIGMA, HEADING_FLOOR, INCL_FLOOR, INCL_PER_LIN_ACC,
    TAU_ACC_S, TAU_MAG_S, VAR_MAX,
};
use super::persist::{Reader, push_vec3};
use crate::quat::Vec3;
use nalgebra::Matrix3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Covariance {
    /// Inclination variance per world axis x, y (rad²), without the
    /// scale-factor part (see [`Covariance::incl_var`]).
    pub incl: f64,
    /// Heading variance, world z (rad²), the same.
    pub heading: f64,
    /// Low-passed `| |a| − g |` (m/s²): the linear-acceleration proxy.
    pub lin_acc: f64,
    /// `g` there: the accelerometer's own gravity, learnt (m/s²; 0 before
    /// the first sample).
    pub gravity: f64,
    /// `v_i` per body axis `i`: the attitude error (world, rad) per unit
    /// scale-factor error of that axis, decayed by the corrections.
    pub scale_v: [Vec3; 3],
}

/// Per-interval inputs of [`Covariance::step`].
pub(crate) struct CovStep<'a> {
    pub dt: f64,
    /// The diagonal of the bias covariance rotated into the world ((rad/s)²).
    pub bias_world: Vec3,
    /// The body rate (rad/s, body frame) and its norm.
    pub w: &'a Vec3,
    pub rate: f64,
    /// The tilt-corrected rotation body → world (the heading's turn about z
    /// changes neither `v_iz` nor `v_ix² + v_iy²`).
    pub r: &'a Matrix3<f64>,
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
            scale_v: [Vec3::zeros(); 3],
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

    /// The inclination variance per world axis x, y, the scale-factor part
    /// included (rad²).
    pub(crate) fn incl_var(&self) -> f64 {
        let q: f64 = self.scale_v.iter().map(|v| v.x * v.x + v.y * v.y).sum();
        clamp(self.incl + 0.5 * GYRO_SCALE_SIGMA * GYRO_SCALE_SIGMA * q)
    }

    /// The heading variance, the scale-factor part included (rad²).
    pub(crate) fn heading_var(&self) -> f64 {
        let q: f64 = self.scale_v.iter().map(|v| v.z * v.z).sum();
        clamp(self.heading + GYRO_SCALE_SIGMA * GYRO_SCALE_SIGMA * q)
    }

    /// The heading (re)starts with variance `p`: what the scale factor did
    /// to the heading before is part of it.
    pub(crate) fn restart_heading(&mut self, p: f64) {
        self.heading = p;
        for v in &mut self.scale_v {
            v.z = 0.0;
        }
    }

    pub(crate) fn step(&mut self, s: &CovStep<'_>) {
        let keep_xy = s.k_incl.map_or(1.0, |k| 1.0 - k);
        let keep_z = s.k_heading.map_or(1.0, |k| 1.0 - k);
        for (i, v) in self.scale_v.iter_mut().enumerate() {
            let turn = s.r.column(i) * (s.w[i] * s.dt);
            v.x = (v.x + turn.x) * keep_xy;
            v.y = (v.y + turn.y) * keep_xy;
            v.z = (v.z + turn.z) * keep_z;
        }
        let scale = GYRO_RATE_ERR * s.rate;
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

    /// Row-major 3×3, world frame, everything included.
    pub(crate) fn matrix(&self) -> [f64; 9] {
        let (i, h) = (self.incl_var(), self.heading_var());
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
            scale_v: [Vec3::zeros(); 3],
        })
    }

    /// The scale-factor sensitivities, saved at the end of the filter's
    /// layout (after the gravity) so that older states restore.
    pub(crate) fn save_scale(&self, w: &mut Vec<f64>) {
        for v in &self.scale_v {
            push_vec3(w, v);
        }
    }

    pub(crate) fn load_scale(&mut self, r: &mut Reader<'_>) -> Option<()> {
        for v in &mut self.scale_v {
            *v = r.vec3()?;
        }
        Some(())
    }
}
