//! Inclination from the accelerometer (after VQF): the specific force is
//! rotated into the almost-inertial frame of the gyro integration and
//! low-passed there ([`TAU_ACC_S`](super::params::TAU_ACC_S)), where gravity
//! stands still and linear accelerations (tapping, vibration, braking, the
//! centripetal part of a rotation) average out; each sample, the correction
//! `q_a` (inertial → world) is turned so that the low-passed force points up.

use super::lowpass::LowPass;
use super::params::Gains;
use super::persist::{Reader, push_quat};
use crate::quat::{Quat, Vec3, identity, mul, normalize};
use crate::rotation::{from_rotation_vector, rotate};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Inclination {
    /// The low-passed specific force in the inertial frame (m/s²).
    lp: LowPass,
    /// The correction from the inertial frame to the world (tilt only).
    pub q_a: Quat,
}

impl Inclination {
    /// Starts from the first accelerometer sample `acc_i` (in the inertial
    /// frame) with correction `q_a`.
    pub(crate) fn new(acc_i: Vec3, q_a: Quat) -> Self {
        Self {
            lp: LowPass::at(acc_i),
            q_a,
        }
    }

    /// A correction that levels `acc_i` (in the inertial frame) with no yaw of
    /// its own: roll and pitch from the force, yaw 0.
    pub(crate) fn level(acc_i: &Vec3) -> Quat {
        let n = acc_i.normalize();
        // The shortest rotation taking n to +z, composed so that its yaw is 0:
        // roll = atan2(n_y, n_z), pitch = atan2(−n_x, √(n_y² + n_z²)).
        let roll = n.y.atan2(n.z);
        let pitch = (-n.x).atan2(n.y.hypot(n.z));
        crate::rotation::from_euler(&crate::rotation::Euler {
            roll,
            pitch,
            yaw: 0.0,
        })
    }

    /// The low-passed specific force (inertial frame, m/s²).
    pub(crate) fn low_passed(&self) -> Vec3 {
        self.lp.out()
    }

    /// Restarts the low-pass at `acc_i` (after a gap).
    pub(crate) fn restart(&mut self, acc_i: Vec3) {
        self.lp = LowPass::at(acc_i);
    }

    /// One accelerometer sample in the inertial frame; returns the world-frame
    /// rotation vector of the correction applied (z component 0).
    pub(crate) fn step(&mut self, acc_i: Vec3, g: &Gains) -> Vec3 {
        let lp = self.lp.step(acc_i, &g.acc_lp);
        let a = rotate(&self.q_a, &lp);
        let norm = a.norm();
        if !norm.is_finite() || norm <= 1e-9 {
            return Vec3::zeros();
        }
        let n = a * (1.0 / norm);
        // The shortest rotation taking n to +z, without trigonometry: for unit
        // u, v it is the quaternion (u × v, 1 + u·v) normalised; here
        // u × z = (n_y, −n_x, 0), u·z = n_z. Its rotation vector (returned, for
        // the bias update) is 2 atan2(|v|, w) v̂ ≈ 2 v / w for the small
        // corrections of every sample after the first.
        let w = 1.0 + n.z;
        if w < 1e-6 {
            // Force pointing down: a half turn about any horizontal axis.
            let c = Vec3::new(std::f64::consts::PI, 0.0, 0.0);
            self.q_a = normalize(&mul(&from_rotation_vector(&c), &self.q_a)).unwrap_or(self.q_a);
            return c;
        }
        let inv = 1.0 / (2.0 * w).sqrt();
        let dq = crate::quat::quat(n.y * inv, -n.x * inv, 0.0, w * inv);
        // Both factors are unit, so the product is unit to rounding: one
        // Newton step for 1/√ keeps it so without a square root.
        let q = mul(&dq, &self.q_a);
        let n2 = q.coords.norm_squared();
        if (n2 - 1.0).abs() < 1e-6 {
            self.q_a = crate::quat::scale(1.5 - 0.5 * n2, &q);
        } else if let Some(q) = normalize(&q) {
            self.q_a = q;
        }
        let v = Vec3::new(n.y, -n.x, 0.0);
        let s2 = v.norm_squared();
        if s2 < 0.01 {
            v * (2.0 / w)
        } else {
            let s = s2.sqrt();
            v * (2.0 * s.atan2(w) / s)
        }
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        self.lp.save(w);
        push_quat(w, &self.q_a);
    }

    pub(crate) fn load(r: &mut Reader<'_>) -> Option<Self> {
        let lp = LowPass::load(r)?;
        let q = r.quat()?;
        // Stored unit (kept as it was, bit for bit); anything else is foreign.
        let q_a = if (crate::quat::norm(&q) - 1.0).abs() < 1e-6 {
            q
        } else {
            identity()
        };
        Some(Self { lp, q_a })
    }
}
