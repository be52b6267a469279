//! Gyro-bias estimation: a Kalman filter on the bias (after VQF). At rest the
//! low-passed gyro measures the bias directly; in motion (`imu`/`marg`) the
//! inclination correction's rate measures the bias's horizontal world
//! components: an uncorrected bias `e` turns the gyro-integrated attitude by
//! `R e` per second, which the accelerometer correction has to undo.
//!
//! That correction follows the specific force low-passed over
//! [`TAU_ACC_S`](super::params::TAU_ACC_S), so its rate is `R e` low-passed
//! too: in motion, where `R` turns within that time, the current `R` maps it
//! to the wrong axes. As VQF does, the measurement model is the low-passed
//! one ([`MotionLp`]): the rate plus the low-passed `R b̂` measures `LP(R) b`.

use super::lowpass::{ButterCoef, LowPassN};
use super::params::{
    BIAS_CLIP, BIAS_MOTION_NOISE, BIAS_REST_NOISE, BIAS_SIGMA_INIT, BIAS_WALK_VAR_PER_S,
};
use super::persist::{Reader, push_vec3};
use crate::quat::Vec3;
use nalgebra::{Matrix2x3, Matrix3, Vector2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BiasFilter {
    /// The estimate, rad/s, in the gyro's frame.
    pub b: Vec3,
    /// Its covariance, (rad/s)².
    pub p: Matrix3<f64>,
}

const P_MAX: f64 = BIAS_SIGMA_INIT * BIAS_SIGMA_INIT;

/// The motion measurement's low-passes, the accelerometer's filter: of the
/// rows x and y of the rotation from the gyro's frame to the world (`H`, six
/// entries) and of `H b̂` (two). `None` until the first sample with an
/// accelerometer correction, and again after a gap.
pub(crate) type MotionLp = Option<LowPassN<8>>;

impl BiasFilter {
    pub(crate) fn new(b0: Vec3) -> Self {
        Self {
            b: b0,
            p: Matrix3::from_diagonal_element(P_MAX),
        }
    }

    /// The largest standard deviation over the axes (rad/s).
    pub(crate) fn sigma(&self) -> f64 {
        self.p.diagonal().max().max(0.0).sqrt()
    }

    /// The random walk over `dt` seconds; no variance grows beyond the start value.
    pub(crate) fn predict(&mut self, dt: f64) {
        for i in 0..3 {
            self.p[(i, i)] = (self.p[(i, i)] + BIAS_WALK_VAR_PER_S * dt).min(P_MAX);
        }
    }

    /// At rest: `z` (the low-passed raw gyro) measures the bias.
    pub(crate) fn rest_update(&mut self, z: Vec3) {
        let w = BIAS_REST_NOISE * BIAS_REST_NOISE;
        let s = self.p + Matrix3::from_diagonal_element(w);
        let Some(s_inv) = s.try_inverse() else { return };
        let k = self.p * s_inv;
        let nu = z - self.b;
        self.apply(k * nu, (Matrix3::identity() - k) * self.p);
    }

    /// One accelerometer correction: `rate` (rad/s, world x and y) is the
    /// inclination correction's rate, negated; `h` the world x and y rows of
    /// the rotation from the gyro's frame to the world. Feeds the low-passes
    /// `lp` (coefficients `c`), and in motion (`!rest`) updates the bias.
    pub(crate) fn motion_step(
        &mut self,
        lp: &mut MotionLp,
        h: &Matrix2x3<f64>,
        rate: Vector2<f64>,
        rest: bool,
        c: &ButterCoef,
    ) {
        // H row by row (the layout of the saved low-pass state), then H b̂.
        let hb = h * self.b;
        let mut x = [0.0; 8];
        x[..6].copy_from_slice(h.transpose().as_slice());
        x[6..].copy_from_slice(hb.as_slice());
        let y = LowPassN::step(lp, &x, c);
        if rest {
            return;
        }
        let h = Matrix2x3::from_row_slice(&y[..6]);
        let predicted = h * self.b;
        let nu = Vector2::new(y[6] - predicted.x, y[7] - predicted.y) + rate;
        self.motion_update(&h, nu);
    }

    /// In motion: `nu` (rad/s, world x and y) is the innovation of the
    /// measurement `h b` (see [`Self::motion_step`]).
    fn motion_update(&mut self, h: &Matrix2x3<f64>, nu: Vector2<f64>) {
        let w = BIAS_MOTION_NOISE * BIAS_MOTION_NOISE;
        let nu = nu.map(|x| x.clamp(-BIAS_CLIP, BIAS_CLIP));
        // Written out for the symmetric P: u, v = P h₀ᵀ, P h₁ᵀ (the columns
        // of P Hᵀ); S = H P Hᵀ + w I, inverted in closed form (2×2);
        // K = P Hᵀ S⁻¹; P ← P − K (P Hᵀ)ᵀ, kept symmetric.
        let p = &self.p;
        let (h0, h1) = (h.row(0), h.row(1));
        let u = p * h0.transpose();
        let v = p * h1.transpose();
        let a = h0.dot(&u.transpose()) + w;
        let b = h0.dot(&v.transpose());
        let d = h1.dot(&v.transpose()) + w;
        let det = a * d - b * b;
        if det.is_nan() || det <= 0.0 {
            return;
        }
        let inv = 1.0 / det;
        let (s00, s01, s11) = (d * inv, -b * inv, a * inv);
        let k0 = u * s00 + v * s01;
        let k1 = u * s01 + v * s11;
        let db = k0 * nu.x + k1 * nu.y;
        let mut next = *p;
        for i in 0..3 {
            for j in i..3 {
                let x = p[(i, j)] - (k0[i] * u[j] + k1[i] * v[j]);
                next[(i, j)] = x;
                next[(j, i)] = x;
            }
        }
        self.apply(db, next);
    }

    fn apply(&mut self, db: Vec3, p: Matrix3<f64>) {
        let b = self.b + db;
        let p = (p + p.transpose()) * 0.5;
        if b.iter().chain(p.iter()).all(|x| x.is_finite()) {
            self.b = b;
            self.p = p;
        }
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        push_vec3(w, &self.b);
        w.extend_from_slice(self.p.as_slice());
    }

    pub(crate) fn load(r: &mut Reader<'_>) -> Option<Self> {
        let b = r.vec3()?;
        let mut p = Matrix3::zeros();
        for x in p.iter_mut() {
            *x = r.f64()?;
        }
        Some(Self { b, p })
    }
}
