//! Hard-iron offset (`marg`): a magnet or magnetised steel fixed on the body
//! adds a constant vector `b` to every magnetometer sample in the body frame,
//! `m = R⁻¹ e + b`. Its measured norm then changes with the orientation
//! (`|m − b|` stays the earth field's), so a norm and dip check flags it as a
//! disturbance for as long as it is there, and its heading error depends on
//! the orientation. While the body turns, the samples lie on a sphere about
//! `b`: `|m|² = 2 m·b + (|e|² − |b|²)` is linear in `b` and `c = |e|² − |b|²`,
//! fitted here by least squares in units of the first sample's norm, with a
//! small ridge towards `b = 0` (a direction the body has not turned about
//! stays 0). Only turning tells a sphere: each sample weighs the angle the
//! body turned over its interval, and the fit forgets per angle turned
//! ([`HARD_IRON_TURN_RAD`]), so a body at rest neither adds nor forgets
//! anything, and a magnet put on (or taken off) is followed within a turn
//! or two.
//!
//! The offset is applied only when it is clearly there: larger than
//! [`HARD_IRON_MIN`] of the field and explaining most of the variation of
//! `|m|²` ([`HARD_IRON_FIT`]); a field that changes with position (a magnet
//! in the room) fits no sphere and is left to the disturbance rejection.

use super::params::{
    HARD_IRON_FIT, HARD_IRON_MIN, HARD_IRON_RIDGE, HARD_IRON_SOLVE_S, HARD_IRON_TURN_RAD,
};
use super::persist::{Reader, push_flag, push_vec3};
use crate::quat::Vec3;
use nalgebra::{Matrix4, Vector4};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HardIron {
    /// The unit of the fit: the first sample's norm (0 before it).
    scale: f64,
    /// Σ w φ φᵀ (upper triangle, row by row), Σ w φ y and Σ w y² over the
    /// samples (forgetting), with φ = (2 m, 1), y = |m|², m in units of
    /// `scale`, w the angle turned.
    a: [f64; 10],
    z: [f64; 4],
    yy: f64,
    /// Angle turned while fitting (rad), and time since the last solve (s).
    fitted_rad: f64,
    since_solve_s: f64,
    /// The offset (stream units) and whether it is applied.
    pub b: Vec3,
    pub active: bool,
}

impl HardIron {
    pub(crate) fn new() -> Self {
        Self {
            scale: 0.0,
            a: [0.0; 10],
            z: [0.0; 4],
            yy: 0.0,
            fitted_rad: 0.0,
            since_solve_s: 0.0,
            b: Vec3::zeros(),
            active: false,
        }
    }

    /// The sample with the applied offset removed.
    pub(crate) fn correct(&self, m: &Vec3) -> Vec3 {
        if self.active { m - self.b } else { *m }
    }

    /// Feeds one magnetometer sample (raw, body frame); `rate` the body's
    /// rotation rate (rad/s), `dt` the interval (s).
    pub(crate) fn step(&mut self, m: &Vec3, rate: f64, dt: f64) {
        if !self.scale.is_normal() {
            self.scale = m.norm();
            if !self.scale.is_normal() {
                self.scale = 0.0;
                return;
            }
        }
        let u = m * (1.0 / self.scale);
        let y = u.norm_squared();
        let turned = rate * dt;
        if !(turned.is_finite() && turned > 0.0) {
            return;
        }
        let keep = 1.0 / (1.0 + turned * (1.0 / HARD_IRON_TURN_RAD));
        let phi = [2.0 * u.x, 2.0 * u.y, 2.0 * u.z, 1.0];
        let mut k = 0;
        for i in 0..4 {
            let wi = turned * phi[i];
            for p in &phi[i..] {
                self.a[k] = self.a[k] * keep + wi * p;
                k += 1;
            }
            self.z[i] = self.z[i] * keep + wi * y;
        }
        self.yy = self.yy * keep + turned * y * y;
        self.fitted_rad += turned;
        self.since_solve_s += dt;
        if self.since_solve_s < HARD_IRON_SOLVE_S {
            return;
        }
        self.since_solve_s = 0.0;
        self.solve()
    }

    fn solve(&mut self) {
        let mut full = Matrix4::zeros();
        let mut k = 0;
        for i in 0..4 {
            for j in i..4 {
                full[(i, j)] = self.a[k];
                full[(j, i)] = self.a[k];
                k += 1;
            }
        }
        let z = Vector4::from(self.z);
        let n = full[(3, 3)];
        let mut a = full;
        for i in 0..3 {
            a[(i, i)] += HARD_IRON_RIDGE * n;
        }
        let fit = a.cholesky().map(|c| c.solve(&z));
        let ok = fit.as_ref().is_some_and(|th| {
            let b = Vec3::new(th[0], th[1], th[2]);
            // Residual of the fit, and of the best sphere about 0 (b = 0,
            // c the mean of y): Σ (y − φᵀθ)² from the sums.
            let s_fit = self.yy - 2.0 * th.dot(&z) + (full * th).dot(th);
            let s_zero = self.yy - z[3] * z[3] / n;
            self.fitted_rad >= HARD_IRON_TURN_RAD
                && b.norm() >= HARD_IRON_MIN
                && s_fit <= HARD_IRON_FIT * s_zero
                && b.iter().all(|x| x.is_finite())
        });
        self.active = ok;
        if let (true, Some(th)) = (ok, fit) {
            self.b = Vec3::new(th[0], th[1], th[2]) * self.scale;
        }
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        w.push(self.scale);
        w.extend_from_slice(&self.a);
        w.extend_from_slice(&self.z);
        w.extend_from_slice(&[self.yy, self.fitted_rad, self.since_solve_s]);
        push_vec3(w, &self.b);
        push_flag(w, self.active);
    }

    pub(crate) fn load(r: &mut Reader<'_>) -> Option<Self> {
        let scale = r.f64()?;
        let mut a = [0.0; 10];
        for x in &mut a {
            *x = r.f64()?;
        }
        let mut z = [0.0; 4];
        for x in &mut z {
            *x = r.f64()?;
        }
        Some(Self {
            scale,
            a,
            z,
            yy: r.f64()?,
            fitted_rad: r.f64()?,
            since_solve_s: r.f64()?,
            b: r.vec3()?,
            active: r.flag()?,
        })
    }
}
