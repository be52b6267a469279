//! Gyro-bias estimation: a Kalman filter on the bias (after VQF). At rest the
//! low-passed gyro measures the bias directly; in motion (`imu`/`marg`) the
//! inclination correction's rate measures the bias's horizontal world
//! components: an uncorrected bias `e` turns the gyro-integrated attitude by
//! `R e` per second, which the accelerometer correction has to undo.

use super::params::{
    BIAS_CLIP, BIAS_MOTION_NOISE, BIAS_REST_NOISE, BIAS_SIGMA_INIT, BIAS_WALK_VAR_PER_S,
};
use super::persist::{Reader, push_vec3};
use crate::quat::Vec3;
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BiasFilter {
    /// The estimate, rad/s, in the gyro's frame.
    pub b: Vec3,
    /// Its covariance, (rad/s)².
    pub p: Matrix3<f64>,
}

const P_MAX: f64 = BIAS_SIGMA_INIT * BIAS_SIGMA_INIT;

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

    /// In motion: `nu` (rad/s, world x and y) is the rate of the inclination
    /// correction, negated; `h` the world x and y rows of the rotation from the
    /// gyro's frame to the world.
    pub(crate) fn motion_update(&mut self, h: &Matrix2x3<f64>, nu: Vector2<f64>) {
        let w = BIAS_MOTION_NOISE * BIAS_MOTION_NOISE;
        let nu = nu.map(|x| x.clamp(-BIAS_CLIP, BIAS_CLIP));
        // P Hᵀ, and S = H P Hᵀ + w I inverted in closed form (2×2).
        let pht = self.p * h.transpose();
        let s = h * pht;
        let (a, b, d) = (s[(0, 0)] + w, s[(0, 1)], s[(1, 1)] + w);
        let det = a * d - b * b;
        if !(det > 0.0) {
            return;
        }
        let s_inv = Matrix2::new(d, -b, -b, a) / det;
        let k = pht * s_inv;
        // (I − K H) P = P − K (P Hᵀ)ᵀ, P being symmetric.
        self.apply(k * nu, self.p - k * pht.transpose());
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
