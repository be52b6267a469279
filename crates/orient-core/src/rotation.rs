//! Rotations by unit quaternions (the specification's section 5): applying a
//! rotation, matrices, Euler angles, slerp, exp and log.
//!
//! Corrections to the specification: Theorem 5.3 calls the group of these
//! transformations "the orthogonal group"; unit quaternions give rotations only,
//! i.e. the special orthogonal group SO(3) (`det R = +1`, no reflections), and the
//! tests check `det R = 1`.

use crate::quat::{Quat, Vec3, conj, mul, norm_squared, pure, quat, scale, vector_part};
use nalgebra::Matrix3;

/// Below this angle the series forms of `sin(x)/x` and friends are used; their
/// truncation error there is below 1e-17 relative.
const SMALL_ANGLE: f64 = 1e-4;

/// `sin(x) / x`, exact to rounding everywhere (series near 0).
#[inline]
#[must_use]
pub fn sinc(x: f64) -> f64 {
    if x.abs() < SMALL_ANGLE {
        let x2 = x * x;
        1.0 - x2 / 6.0 + x2 * x2 / 120.0
    } else {
        x.sin() / x
    }
}

/// Rotates `v` by the unit quaternion `q`: the vector part of `q ⊗ (v, 0) ⊗ q*`
/// (eq. 5.1 / 5.5). With an attitude `q` (body → world) this maps body
/// coordinates to world coordinates.
#[inline]
#[must_use]
pub fn rotate(q: &Quat, v: &Vec3) -> Vec3 {
    vector_part(&mul(&mul(q, &pure(v)), &conj(q)))
}

/// The rotation matrix of eq. 5.2/5.4: `R v = vector part of q ⊗ (v,0) ⊗ q*`.
///
/// Derivation (eq. 5.3): with `q = (u, w)` and `(v, 0)`, eq. 4.2 gives
/// `q ⊗ (v,0) = (w v + u × v, −u·v)`, and multiplying by `q* = (−u, w)` on the
/// right, again by eq. 4.2,
/// `R v = (w² − u·u) v + 2 (u·v) u + 2 w (u × v)`.
/// For a unit quaternion `w² − u·u = 1 − 2 u·u`, so column by column
/// ```text
///     | 1−2(y²+z²)   2(xy−zw)    2(xz+yw)  |
/// R = | 2(xy+zw)     1−2(x²+z²)  2(yz−xw)  |
///     | 2(xz−yw)     2(yz+xw)    1−2(x²+y²)|
/// ```
/// Here the products are scaled by `2/‖q‖²`, so a slightly non-unit `q` still
/// yields its rotation (the homogeneous form); `q` must not be zero.
#[must_use]
pub fn to_matrix(q: &Quat) -> Matrix3<f64> {
    scaled_matrix(q, 2.0 / norm_squared(q))
}

/// [`to_matrix`] of a `q` known to be unit to rounding (a product of unit
/// quaternions): the scale taken as 2, without the division.
pub(crate) fn unit_to_matrix(q: &Quat) -> Matrix3<f64> {
    scaled_matrix(q, 2.0)
}

fn scaled_matrix(q: &Quat, s: f64) -> Matrix3<f64> {
    let (x, y, z, w) = (q.coords.x, q.coords.y, q.coords.z, q.coords.w);
    let (xx, yy, zz) = (s * x * x, s * y * y, s * z * z);
    let (xy, xz, yz) = (s * x * y, s * x * z, s * y * z);
    let (xw, yw, zw) = (s * x * w, s * y * w, s * z * w);
    Matrix3::new(
        1.0 - (yy + zz),
        xy - zw,
        xz + yw,
        xy + zw,
        1.0 - (xx + zz),
        yz - xw,
        xz - yw,
        yz + xw,
        1.0 - (xx + yy),
    )
}

/// The unit quaternion of a rotation matrix, by Shepperd's method: of the four
/// squared components `4w² = 1 + tr R`, `4x² = 1 + 2R₀₀ − tr R`, ... the largest
/// is taken under the square root and the others follow from off-diagonal
/// sums/differences, so there is no cancellation near 180° rotations. The result
/// has `w ≥ 0` where `w` is the pivot, and is renormalised (a slightly
/// non-orthogonal input gives the nearest-looking unit quaternion, not NaN).
#[must_use]
pub fn from_matrix(r: &Matrix3<f64>) -> Quat {
    let tr = r[(0, 0)] + r[(1, 1)] + r[(2, 2)];
    let q = if tr >= r[(0, 0)] && tr >= r[(1, 1)] && tr >= r[(2, 2)] {
        let s = 2.0 * (1.0 + tr).max(0.0).sqrt(); // 4w
        quat(
            (r[(2, 1)] - r[(1, 2)]) / s,
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(1, 0)] - r[(0, 1)]) / s,
            0.25 * s,
        )
    } else if r[(0, 0)] >= r[(1, 1)] && r[(0, 0)] >= r[(2, 2)] {
        let s = 2.0 * (1.0 + r[(0, 0)] - r[(1, 1)] - r[(2, 2)]).max(0.0).sqrt(); // 4x
        quat(
            0.25 * s,
            (r[(0, 1)] + r[(1, 0)]) / s,
            (r[(0, 2)] + r[(2, 0)]) / s,
            (r[(2, 1)] - r[(1, 2)]) / s,
        )
    } else if r[(1, 1)] >= r[(2, 2)] {
        let s = 2.0 * (1.0 - r[(0, 0)] + r[(1, 1)] - r[(2, 2)]).max(0.0).sqrt(); // 4y
        quat(
            (r[(0, 1)] + r[(1, 0)]) / s,
            0.25 * s,
            (r[(1, 2)] + r[(2, 1)]) / s,
            (r[(0, 2)] - r[(2, 0)]) / s,
        )
    } else {
        let s = 2.0 * (1.0 - r[(0, 0)] - r[(1, 1)] + r[(2, 2)]).max(0.0).sqrt(); // 4z
        quat(
            (r[(0, 2)] + r[(2, 0)]) / s,
            (r[(1, 2)] + r[(2, 1)]) / s,
            0.25 * s,
            (r[(1, 0)] - r[(0, 1)]) / s,
        )
    };
    crate::quat::normalize(&q).unwrap_or_else(crate::quat::identity)
}

/// Euler angles, intrinsic Z-Y'-X'': `R = Rz(yaw) · Ry(pitch) · Rx(roll)`,
/// radians, `pitch ∈ [−π/2, π/2]`, roll and yaw in `(−π, π]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Euler {
    /// Rotation about the body x axis (applied last), rad.
    pub roll: f64,
    /// Rotation about the intermediate y axis, rad, in [−π/2, π/2].
    pub pitch: f64,
    /// Rotation about the world z axis (applied first), rad.
    pub yaw: f64,
}

/// Below this `cos(pitch)` (≈ 1e-13 rad from ±π/2) roll and yaw are treated as
/// inseparable (gimbal lock) and roll is reported as 0; that costs a rotation
/// error of about twice this value (rad) at most. (At exact lock, rounding
/// leaves `cos(pitch)` below 6e-16, far under the threshold.)
const GIMBAL_COS: f64 = 1e-13;

/// Euler angles of a unit quaternion (see [`Euler`]). At gimbal lock
/// (`|pitch| = π/2`) roll and yaw are not separable; roll is reported as 0
/// and the whole rotation about z goes into yaw, so that [`from_euler`] of the
/// result gives the same rotation back.
///
/// Method (robust near gimbal lock, after M. Day, "Extracting Euler angles
/// from a rotation matrix"): roll from the last row, `pitch = atan2(−R₂₀,
/// ‖(R₀₀, R₁₀)‖)` (accurate to rounding even at ±π/2, unlike `asin`), and yaw
/// from `R · Rx(roll)ᵀ = Rz(yaw) Ry(pitch)`, whose entries `(0,1) = −sin yaw`
/// and `(1,1) = cos yaw` do not vanish at gimbal lock. Near lock the roll is
/// ill-conditioned, but yaw is computed *for that roll*, so
/// `from_euler(to_euler(q))` is `q` to about 2e-13 rad everywhere (to rounding
/// away from the lock threshold); the former `asin` form was off by up to
/// 1.4e-6 rad within 1.4e-6 rad of ±π/2.
#[must_use]
pub fn to_euler(q: &Quat) -> Euler {
    let r = to_matrix(q);
    // R = Rz Ry Rx  =>  R20 = −sin p, R21 = cos p sin r, R22 = cos p cos r,
    //                    R10 = sin y cos p, R00 = cos y cos p.
    let cp = r[(0, 0)].hypot(r[(1, 0)]);
    let pitch = (-r[(2, 0)]).atan2(cp);
    let roll = if cp > GIMBAL_COS {
        r[(2, 1)].atan2(r[(2, 2)])
    } else {
        0.0
    };
    let (sr, cr) = roll.sin_cos();
    // M = R Rx(roll)ᵀ: M01 = R01 cr − R02 sr = −sin y, M11 = R11 cr − R12 sr = cos y.
    let yaw = (r[(0, 2)] * sr - r[(0, 1)] * cr).atan2(r[(1, 1)] * cr - r[(1, 2)] * sr);
    Euler { roll, pitch, yaw }
}

/// The unit quaternion `qz(yaw) ⊗ qy(pitch) ⊗ qx(roll)` (see [`Euler`]).
#[must_use]
pub fn from_euler(e: &Euler) -> Quat {
    let (sr, cr) = (0.5 * e.roll).sin_cos();
    let (sp, cp) = (0.5 * e.pitch).sin_cos();
    let (sy, cy) = (0.5 * e.yaw).sin_cos();
    mul(
        &mul(&quat(0.0, 0.0, sy, cy), &quat(0.0, sp, 0.0, cp)),
        &quat(sr, 0.0, 0.0, cr),
    )
}

/// The quaternion exponential `exp(v, s) = eˢ (v̂ sin‖v‖, cos‖v‖)`, with the
/// series of `sin‖v‖/‖v‖` near zero so that tiny vectors lose no precision.
#[must_use]
pub fn exp(q: &Quat) -> Quat {
    let v = vector_part(q);
    let a = v.norm();
    let e = q.coords.w.exp();
    let k = e * sinc(a);
    quat(k * v.x, k * v.y, k * v.z, e * a.cos())
}

/// The quaternion logarithm `log q = (v̂ atan2(‖v‖, w), ln‖q‖)`; the principal
/// branch (angle in [0, π]). `log 0` is `(0, −∞)`.
#[must_use]
pub fn log(q: &Quat) -> Quat {
    let v = vector_part(q);
    let a = v.norm();
    let n = norm_squared(q).sqrt();
    let theta = a.atan2(q.coords.w);
    // theta / a, with the series near a = 0 (where theta ≈ a / w).
    let k = if a < SMALL_ANGLE * n.max(f64::MIN_POSITIVE) {
        if q.coords.w > 0.0 {
            let r = a / q.coords.w;
            (1.0 - r * r / 3.0) / q.coords.w
        } else if a == 0.0 {
            0.0 // w ≤ 0 and no axis: the angle π has no defined axis; pick none.
        } else {
            theta / a
        }
    } else {
        theta / a
    };
    quat(k * v.x, k * v.y, k * v.z, n.ln())
}

/// The unit quaternion of a rotation vector (axis × angle, rad):
/// `exp(½ (φ, 0)) = (φ̂ sin(‖φ‖/2), cos(‖φ‖/2))`.
#[inline]
#[must_use]
pub fn from_rotation_vector(phi: &Vec3) -> Quat {
    let half = 0.5 * phi.norm();
    // One sin_cos for both parts: this is the integrators' hot path.
    let (s, c) = half.sin_cos();
    let k = if half < SMALL_ANGLE {
        let h2 = half * half;
        0.5 * (1.0 - h2 / 6.0 + h2 * h2 / 120.0)
    } else {
        0.5 * s / half
    };
    quat(k * phi.x, k * phi.y, k * phi.z, c)
}

/// The rotation vector of a unit quaternion (`2 log q`), angle in [0, π]: the
/// sign of `q` does not matter (double cover).
#[must_use]
pub fn to_rotation_vector(q: &Quat) -> Vec3 {
    let q = if q.coords.w < 0.0 { -*q } else { *q };
    vector_part(&log(&q)) * 2.0
}

/// The rotation angle (rad, in [0, π]) between two unit quaternions as
/// rotations: `2 acos |⟨a, b⟩|`, computed with atan2 for accuracy near 0.
#[must_use]
pub fn angle_between(a: &Quat, b: &Quat) -> f64 {
    let d = mul(&conj(a), b);
    let v = vector_part(&d).norm();
    2.0 * v.atan2(d.coords.w.abs())
}

/// Spherical linear interpolation from `a` (at `t = 0`) to `b` (at `t = 1`) along
/// the shorter arc. Never panics and never returns NaN for finite unit inputs:
/// nearly equal inputs fall back to normalised linear interpolation, and inputs
/// on opposite hemispheres (`⟨a, b⟩ < 0`, the same rotation family reached the
/// long way) are handled by flipping `b`, so the result is continuous in `t`.
/// `t` outside [0, 1] extrapolates.
#[must_use]
pub fn slerp(a: &Quat, b: &Quat, t: f64) -> Quat {
    let mut d = a.coords.dot(&b.coords);
    let b = if d < 0.0 {
        d = -d;
        -*b
    } else {
        *b
    };
    let (ka, kb) = if d > 1.0 - 1e-9 {
        (1.0 - t, t)
    } else {
        // θ from atan2 of (‖a − b·d‖-ish) would be overkill: d ∈ [0, 1 − 1e-9].
        let theta = d.acos();
        let s = theta.sin();
        (((1.0 - t) * theta).sin() / s, (t * theta).sin() / s)
    };
    let q = crate::quat::add(&scale(ka, a), &scale(kb, &b));
    crate::quat::normalize(&q).unwrap_or(*a)
}
