//! Property tests for every law the specification states (sections 1–5), in its corrected form where it has typos: eq. 4.7 writes the scalar part of the cross term as `+v1·v2` (it is `−v1·v2`, eq. 4.2), eq. 3.2 writes `z𝐳` (it means `z𝐤`), and Theorem 5.3 says "the orthogonal group" (unit quaternions give the special orthogonal group SO(3): `det R = +1`, handedness kept); the corrected statements are what is tested here.
//!
//! Quaternions are drawn with components in `[−10, 10)`; unit ones by
//! normalising draws of norm above 0.1. Every floating-point comparison uses a
//! tolerance scaled to the magnitudes involved (`TOL` times the product or sum
//! of the operands' norms), so the tests stay tight without being flaky.
//! Cross-checks against nalgebra's own quaternion operations (`*`, conjugate,
//! rotation, matrix, scaled axis, exp/ln, slerp) make sure the conventions agree.
//! The plain `worked_identities` module checks the specification's identities
//! with concrete numbers (e.g. `i ⊗ j = k` exactly); `normalize_whole_range`
//! normalisation over every f64. One test binary; this file holds the
//! strategies and helpers the modules share.

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use orient_core::quat::{
    Quat, Vec3, add, commutator, conj, cross_q, dot_q, identity, inverse, mul, norm, normalize,
    pure, quat, scalar, scalar_part, scale, vector_part,
};
use orient_core::rotation::{
    Euler, angle_between, exp, from_euler, from_matrix, from_rotation_vector, log, rotate, slerp,
    to_euler, to_matrix, to_rotation_vector,
};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

mod algebra;
mod kinematics;
mod normalize_whole_range;
mod rotations;
mod worked_identities;

/// Relative tolerance: a few dozen ulps of the magnitudes involved.
const TOL: f64 = 1e-13;

/// 256 cases per property; failures are reported (with the shrunk input) but
/// not persisted to regression files next to the sources.
fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------- strategies

fn comp() -> impl Strategy<Value = f64> {
    -10.0f64..10.0
}

prop_compose! {
    /// Any quaternion with components in [−10, 10).
    fn any_quat()(x in comp(), y in comp(), z in comp(), w in comp()) -> Quat {
        quat(x, y, z, w)
    }
}

/// A unit quaternion: a non-tiny draw, normalised.
fn unit_quat() -> impl Strategy<Value = Quat> {
    any_quat().prop_filter_map("norm > 0.1", |q| {
        if norm(&q) > 0.1 { normalize(&q) } else { None }
    })
}

prop_compose! {
    /// Any 3-vector with components in [−10, 10).
    fn vec3()(x in comp(), y in comp(), z in comp()) -> Vec3 {
        Vec3::new(x, y, z)
    }
}

/// A unit 3-vector (rotation axis).
fn axis() -> impl Strategy<Value = Vec3> {
    vec3().prop_filter_map("norm > 0.1", |v| {
        let n = v.norm();
        (n > 0.1).then(|| v / n)
    })
}

/// A scalar in [−10, 10).
fn real() -> impl Strategy<Value = f64> {
    comp()
}

/// A small positive number, log-uniform in [1e-16, 1e-2], or exactly 0.
fn tiny() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), (-16.0f64..-2.0).prop_map(|e| 10f64.powf(e))]
}

/// Euler angles away from the branch cuts and from gimbal lock.
fn regular_euler() -> impl Strategy<Value = Euler> {
    let m = 1e-3;
    (
        (-PI + m)..(PI - m),
        (-FRAC_PI_2 + m)..(FRAC_PI_2 - m),
        (-PI + m)..(PI - m),
    )
        .prop_map(|(roll, pitch, yaw)| Euler { roll, pitch, yaw })
}

// ---------------------------------------------------------------- helpers

/// `|a − b| ≤ TOL · scale` (scale at least 1).
fn close_q(a: &Quat, b: &Quat, scale: f64, what: &str) -> Result<(), TestCaseError> {
    let err = (a.coords - b.coords).norm();
    let tol = TOL * scale.max(1.0);
    prop_assert!(
        err <= tol,
        "{what}: {a:?} vs {b:?}, |diff| = {err:e} > {tol:e}"
    );
    Ok(())
}

/// `a == ±b`, within `TOL · scale`.
fn close_q_pm(a: &Quat, b: &Quat, scale: f64, what: &str) -> Result<(), TestCaseError> {
    let err = (a.coords - b.coords)
        .norm()
        .min((a.coords + b.coords).norm());
    let tol = TOL * scale.max(1.0);
    prop_assert!(
        err <= tol,
        "{what}: {a:?} vs ±{b:?}, |diff| = {err:e} > {tol:e}"
    );
    Ok(())
}

fn close_v(a: &Vec3, b: &Vec3, scale: f64, what: &str) -> Result<(), TestCaseError> {
    let err = (a - b).norm();
    let tol = TOL * scale.max(1.0);
    prop_assert!(
        err <= tol,
        "{what}: {a:?} vs {b:?}, |diff| = {err:e} > {tol:e}"
    );
    Ok(())
}

fn neg(q: &Quat) -> Quat {
    scale(-1.0, q)
}

fn sub(a: &Quat, b: &Quat) -> Quat {
    add(a, &neg(b))
}

fn zero() -> Quat {
    quat(0.0, 0.0, 0.0, 0.0)
}

fn rz(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
}
fn ry(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::y_axis(), a).matrix()
}
fn rx(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::x_axis(), a).matrix()
}

/// The unit quaternion of a rotation by `angle` about the unit `axis`.
fn axis_angle(axis: &Vec3, angle: f64) -> Quat {
    let (s, c) = (0.5 * angle).sin_cos();
    quat(s * axis.x, s * axis.y, s * axis.z, c)
}
