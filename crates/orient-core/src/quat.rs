//! The quaternion ring and vector space of the specification's sections 1–4.
//!
//! [`Quat`] is nalgebra's `Quaternion<f64>`: its `coords` are `[x, y, z, w]`,
//! the order of eq. 1.1. The functions here spell the specification's
//! operations out so that each one can be read against its equation; the
//! property tests in `tests/laws.rs` check every law the specification states.
//!
//! Corrections to the specification (tested in their corrected form):
//! - eq. 3.2 writes `z·𝐳`; it means `q = x𝐢 + y𝐣 + z𝐤 + w𝟏`.
//! - eq. 4.7 writes the scalar part of `q2 ⊗ q1`'s cross term as `+v1·v2`; by
//!   eq. 4.2 it is `−v1·v2` in both products, and the two cancel, so the
//!   commutator (eq. 4.6) is still `2 q1 × q2`.
//! - eq. 4.1 writes `p + q` and `p0 + q0`; it means `v1 + v2` and `s1 + s2`.

use nalgebra::{Matrix3, Quaternion, Vector3, Vector4};

/// A quaternion `(x, y, z, w)`; not necessarily of unit norm.
pub type Quat = Quaternion<f64>;
/// A 3×3 matrix (rotation matrices: `v_world = R · v_body`).
pub type Mat3 = Matrix3<f64>;
/// A 3-vector (rate in rad/s, position in m, force in N: the name says which).
pub type Vec3 = Vector3<f64>;

/// Builds `(x, y, z, w)` in the specification's order (nalgebra's
/// `Quaternion::new` takes `w` first, which is easy to get wrong).
#[inline]
#[must_use]
pub fn quat(x: f64, y: f64, z: f64, w: f64) -> Quat {
    Quaternion::from(Vector4::new(x, y, z, w))
}

/// The identity rotation `(0, 0, 0, 1)`.
#[inline]
#[must_use]
pub fn identity() -> Quat {
    quat(0.0, 0.0, 0.0, 1.0)
}

/// `[x, y, z, w]`.
#[inline]
#[must_use]
pub fn to_xyzw(q: &Quat) -> [f64; 4] {
    [q.coords.x, q.coords.y, q.coords.z, q.coords.w]
}

/// From `[x, y, z, w]`.
#[inline]
#[must_use]
pub fn from_xyzw(a: [f64; 4]) -> Quat {
    quat(a[0], a[1], a[2], a[3])
}

/// The pure quaternion `(v, 0)` of section 4.
#[inline]
#[must_use]
pub fn pure(v: &Vec3) -> Quat {
    quat(v.x, v.y, v.z, 0.0)
}

/// The scalar quaternion `(0, 0, 0, s)` of eq. 2.1.
#[inline]
#[must_use]
pub fn scalar(s: f64) -> Quat {
    quat(0.0, 0.0, 0.0, s)
}

/// The vector part `v` of `q = (v, s)` (Definition 4.1).
#[inline]
#[must_use]
pub fn vector_part(q: &Quat) -> Vec3 {
    Vec3::new(q.coords.x, q.coords.y, q.coords.z)
}

/// The scalar part `s` of `q = (v, s)` (Definition 4.1).
#[inline]
#[must_use]
pub fn scalar_part(q: &Quat) -> f64 {
    q.coords.w
}

/// Quaternion addition, eq. 1.2 (component-wise).
#[inline]
#[must_use]
pub fn add(a: &Quat, b: &Quat) -> Quat {
    Quaternion::from(a.coords + b.coords)
}

/// Scalar multiple `s q`, eq. 2.1 (equal to `(0,0,0,s) ⊗ q`).
#[inline]
#[must_use]
pub fn scale(s: f64, q: &Quat) -> Quat {
    Quaternion::from(q.coords * s)
}

/// The Hamilton product of eq. 1.3, written out component by component.
///
/// ```text
/// x = w1 x2 + x1 w2 + y1 z2 − z1 y2
/// y = w1 y2 − x1 z2 + y1 w2 + z1 x2
/// z = w1 z2 + x1 y2 − y1 x2 + z1 w2
/// w = w1 w2 − x1 x2 − y1 y2 − z1 z2
/// ```
#[inline]
#[must_use]
pub fn mul(a: &Quat, b: &Quat) -> Quat {
    let (x1, y1, z1, w1) = (a.coords.x, a.coords.y, a.coords.z, a.coords.w);
    let (x2, y2, z2, w2) = (b.coords.x, b.coords.y, b.coords.z, b.coords.w);
    quat(
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    )
}

/// The conjugate `q* = (−x, −y, −z, w)`, eq. 1.4.
#[inline]
#[must_use]
pub fn conj(q: &Quat) -> Quat {
    quat(-q.coords.x, -q.coords.y, -q.coords.z, q.coords.w)
}

/// The squared Euclidean norm `x² + y² + z² + w²`.
#[inline]
#[must_use]
pub fn norm_squared(q: &Quat) -> f64 {
    q.coords.norm_squared()
}

/// The Euclidean norm `‖q‖`.
#[inline]
#[must_use]
pub fn norm(q: &Quat) -> f64 {
    q.coords.norm()
}

/// The multiplicative inverse `q⁻¹ = q* / ‖q‖²` (Theorem 1.5), or `None` for a
/// quaternion with zero (or non-finite) norm, which has none.
#[must_use]
pub fn inverse(q: &Quat) -> Option<Quat> {
    let n2 = norm_squared(q);
    if n2 > 0.0 && n2.is_finite() {
        Some(scale(1.0 / n2, &conj(q)))
    } else {
        None
    }
}

/// `q / ‖q‖`, or `None` when `q` is zero or has a non-finite component.
///
/// Every finite non-zero `q` has a direction, and gets it as a unit quaternion
/// to rounding (a few ulps), however large or small its components: where
/// `‖q‖²` would overflow, underflow or lose bits as a subnormal (components
/// beyond about 1e±150), `q` is first divided by its largest |component|
/// (a scaled norm, as LAPACK's `dnrm2` does), so the squares stay in `[0, 4]`.
///
/// Idempotent: a `q` that is already unit to rounding (`|‖q‖² − 1| ≤`
/// [`UNIT_TOLERANCE_2`], i.e. `‖q‖` within 8 ε of 1) comes back bit for bit,
/// and every result of `normalize` is such a `q`, so
/// `normalize(normalize(q)) == normalize(q)` exactly.
#[must_use]
pub fn normalize(q: &Quat) -> Option<Quat> {
    // ‖q‖² within 2^±1000: a normal number, far from overflow, so the
    // one-pass `1/√‖q‖²` is exact to rounding (the usual, fast case).
    const SAFE_LO_2: f64 = f64::from_bits((1023 - 1000) << 52); // 2^-1000
    const SAFE_HI_2: f64 = f64::from_bits((1023 + 1000) << 52); // 2^1000
    let n2 = norm_squared(q);
    if (n2 - 1.0).abs() <= UNIT_TOLERANCE_2 {
        return Some(*q);
    }
    if (SAFE_LO_2..=SAFE_HI_2).contains(&n2) {
        return Some(scale(1.0 / n2.sqrt(), q));
    }
    let m = q.coords.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if !(m > 0.0 && q.coords.iter().all(|x| x.is_finite())) {
        return None;
    }
    // Each component of `s` is in [-1, 1] and the largest is ±1: ‖s‖ ∈ [1, 2].
    let s = Quaternion::from(q.coords / m);
    Some(scale(1.0 / norm(&s), &s))
}

/// How far a computed `‖q‖²` may be from 1 for `q` to count as unit to
/// rounding in [`normalize`]: 16 ε (so `‖q‖` within 8 ε of 1). The results of
/// `normalize` stay inside it with room to spare: with unit roundoff
/// `u = ε/2`, the computed `1/‖q‖` is off by at most 3.5 u (4.5 u on the
/// scaled path), each scaled component adds 1 u, so the true `‖r‖²` is within
/// 11 u of 1 and its computed value (4 more roundings) within 15 u < 32 u.
pub const UNIT_TOLERANCE_2: f64 = 16.0 * f64::EPSILON;

/// The "dot product" quaternion of eq. 4.4: `(0, v1 · v2)` — a scalar
/// quaternion of the vector parts' dot product (the scalar parts are ignored).
#[inline]
#[must_use]
pub fn dot_q(a: &Quat, b: &Quat) -> Quat {
    scalar(vector_part(a).dot(&vector_part(b)))
}

/// The "cross product" quaternion of eq. 4.5: `(v1 × v2, 0)`.
#[inline]
#[must_use]
pub fn cross_q(a: &Quat, b: &Quat) -> Quat {
    pure(&vector_part(a).cross(&vector_part(b)))
}

/// The commutator `q1 ⊗ q2 − q2 ⊗ q1` (Theorem 4.2), which equals `2 q1 × q2`.
#[inline]
#[must_use]
pub fn commutator(a: &Quat, b: &Quat) -> Quat {
    Quaternion::from(mul(a, b).coords - mul(b, a).coords)
}
