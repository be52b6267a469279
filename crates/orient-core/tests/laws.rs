//! Property tests for every law the specification states (sections 1–5), in its corrected form where it has typos: eq. 4.7 writes the scalar part of the cross term as `+v1·v2` (it is `−v1·v2`, eq. 4.2), eq. 3.2 writes `z𝐳` (it means `z𝐤`), and Theorem 5.3 says "the orthogonal group" (unit quaternions give the special orthogonal group SO(3): `det R = +1`, handedness kept); the corrected statements are what is tested here.
//!
//! Quaternions are drawn with components in `[−10, 10)`; unit ones by
//! normalising draws of norm above 0.1. Every floating-point comparison uses a
//! tolerance scaled to the magnitudes involved (`TOL` times the product or sum
//! of the operands' norms), so the tests stay tight without being flaky.
//! Cross-checks against nalgebra's own quaternion operations (`*`, conjugate,
//! rotation, matrix, scaled axis, exp/ln, slerp) make sure the conventions agree.
//! The plain `worked_identities` module at the end checks the specification's
//! identities with concrete numbers (e.g. `i ⊗ j = k` exactly).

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

// ------------------------------------------------ Theorem 1.4: (H, ⊕) is a commutative group

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t1_4_addition_is_associative(a in any_quat(), b in any_quat(), c in any_quat()) {
        let l = add(&a, &add(&b, &c));
        let r = add(&add(&a, &b), &c);
        close_q(&l, &r, norm(&a) + norm(&b) + norm(&c), "q1 ⊕ (q2 ⊕ q3) = (q1 ⊕ q2) ⊕ q3")?;
    }

    #[test]
    fn t1_4_addition_is_commutative(a in any_quat(), b in any_quat()) {
        // Exact: each component is one IEEE addition.
        prop_assert_eq!(add(&a, &b), add(&b, &a));
    }

    #[test]
    fn t1_4_zero_is_the_additive_identity(a in any_quat()) {
        prop_assert_eq!(add(&a, &zero()), a);
        prop_assert_eq!(add(&zero(), &a), a);
    }

    #[test]
    fn t1_4_negation_is_the_additive_inverse(a in any_quat()) {
        let m = neg(&a);
        prop_assert_eq!(m.coords, -a.coords, "−q = (−x, −y, −z, −w)");
        prop_assert_eq!(add(&a, &m), zero());
        prop_assert_eq!(add(&m, &a), zero());
        prop_assert_eq!(sub(&a, &a), zero(), "q ⊖ q = e0");
    }
}

// ------------------------------------------------ Theorem 1.5: (H∖0, ⊗) is a non-commutative group

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t1_5_multiplication_is_associative(a in any_quat(), b in any_quat(), c in any_quat()) {
        let l = mul(&a, &mul(&b, &c));
        let r = mul(&mul(&a, &b), &c);
        close_q(&l, &r, norm(&a) * norm(&b) * norm(&c), "q1 ⊗ (q2 ⊗ q3) = (q1 ⊗ q2) ⊗ q3")?;
    }

    #[test]
    fn t1_5_one_is_the_multiplicative_identity(a in any_quat()) {
        // Exact: every product with 0 or 1 is exact.
        prop_assert_eq!(mul(&a, &identity()), a);
        prop_assert_eq!(mul(&identity(), &a), a);
    }

    #[test]
    fn t1_5_inverse_is_two_sided(a in any_quat()) {
        prop_assume!(norm(&a) > 1e-3);
        let inv = inverse(&a).expect("a non-zero quaternion has an inverse");
        close_q(&mul(&a, &inv), &identity(), 1.0, "q ⊗ q⁻¹ = 1")?;
        close_q(&mul(&inv, &a), &identity(), 1.0, "q⁻¹ ⊗ q = 1")?;
    }

    #[test]
    fn t1_5_multiplication_is_not_commutative_in_general(a in any_quat(), b in any_quat()) {
        // q1 ⊗ q2 = q2 ⊗ q1 exactly when the vector parts are parallel
        // (Theorem 4.2), so the difference is 2 |v1 × v2|.
        let d = (mul(&a, &b).coords - mul(&b, &a).coords).norm();
        let want = 2.0 * vector_part(&a).cross(&vector_part(&b)).norm();
        prop_assert!((d - want).abs() <= TOL * norm(&a) * norm(&b) + 1e-300);
    }
}

// ------------------------------------------------ Theorem 1.6: distributivity

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t1_6_left_distributivity(a in any_quat(), b in any_quat(), c in any_quat()) {
        let l = mul(&a, &add(&b, &c));
        let r = add(&mul(&a, &b), &mul(&a, &c));
        close_q(&l, &r, norm(&a) * (norm(&b) + norm(&c)), "q1 ⊗ (q2 ⊕ q3)")?;
    }

    #[test]
    fn t1_6_right_distributivity(a in any_quat(), b in any_quat(), c in any_quat()) {
        let l = mul(&add(&a, &b), &c);
        let r = add(&mul(&a, &c), &mul(&b, &c));
        close_q(&l, &r, (norm(&a) + norm(&b)) * norm(&c), "(q1 ⊕ q2) ⊗ q3")?;
    }
}

// ------------------------------------------------ Definition 1.7 / Theorem 1.8: the conjugate

proptest! {
    #![proptest_config(config())]

    #[test]
    fn d1_7_conjugate_negates_the_vector_part(a in any_quat()) {
        let c = conj(&a);
        prop_assert_eq!(vector_part(&c), -vector_part(&a));
        prop_assert_eq!(scalar_part(&c), scalar_part(&a));
    }

    #[test]
    fn t1_8_conjugate_is_an_involution(a in any_quat()) {
        prop_assert_eq!(conj(&conj(&a)), a);
    }

    #[test]
    fn t1_8_conjugate_of_a_sum(a in any_quat(), b in any_quat()) {
        prop_assert_eq!(conj(&add(&a, &b)), add(&conj(&a), &conj(&b)));
    }

    #[test]
    fn t1_8_conjugate_of_a_product_reverses_the_order(a in any_quat(), b in any_quat()) {
        let l = conj(&mul(&a, &b));
        let r = mul(&conj(&b), &conj(&a));
        close_q(&l, &r, norm(&a) * norm(&b), "(q1 ⊗ q2)* = q2* ⊗ q1*")?;
        // Not the same order: (q1 q2)* = q1* q2* only when they commute.
        let wrong = mul(&conj(&a), &conj(&b));
        let gap = (l.coords - wrong.coords).norm();
        let expect = 2.0 * vector_part(&a).cross(&vector_part(&b)).norm();
        prop_assert!((gap - expect).abs() <= TOL * norm(&a) * norm(&b) + 1e-300);
    }

    #[test]
    fn t1_8_norm_is_multiplicative(a in any_quat(), b in any_quat()) {
        let l = norm(&mul(&a, &b));
        let r = norm(&a) * norm(&b);
        prop_assert!((l - r).abs() <= TOL * r.max(1.0), "‖q1 q2‖ = {l}, ‖q1‖‖q2‖ = {r}");
    }

    #[test]
    fn t1_8_q_times_conjugate_is_the_squared_norm(a in any_quat()) {
        let n2 = norm(&a) * norm(&a);
        close_q(&mul(&a, &conj(&a)), &scalar(n2), n2, "q q* = ‖q‖²")?;
        close_q(&mul(&conj(&a), &a), &scalar(n2), n2, "q* q = ‖q‖²")?;
        let inv = inverse(&a).expect("non-zero");
        close_q(&inv, &scale(1.0 / n2, &conj(&a)), 1.0 / norm(&a), "q⁻¹ = q*/‖q‖²")?;
    }
}

// ------------------------------------------------ Section 2: scalars as quaternions

proptest! {
    #![proptest_config(config())]

    #[test]
    fn eq2_1_scalar_multiple_is_the_product_with_a_scalar_quaternion(s in real(), a in any_quat()) {
        let sq = scale(s, &a);
        prop_assert_eq!(sq.coords, a.coords * s);
        // (0,0,0,s) ⊗ q has the zero terms added in; the result is exact.
        prop_assert_eq!(mul(&scalar(s), &a), sq);
        // Scalars commute with every quaternion.
        prop_assert_eq!(mul(&a, &scalar(s)), sq);
    }

    #[test]
    fn eq2_2_scalar_sum_adds_to_w(s in real(), a in any_quat()) {
        let r = add(&scalar(s), &a);
        prop_assert_eq!(r, quat(a.coords.x, a.coords.y, a.coords.z, s + a.coords.w));
    }
}

// ------------------------------------------------ Theorem 3.1: vector space over ℝ

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t3_1_compatibility(s1 in real(), s2 in real(), a in any_quat()) {
        let l = scale(s1, &scale(s2, &a));
        let r = scale(s1 * s2, &a);
        close_q(&l, &r, s1.abs() * s2.abs() * norm(&a), "s1 (s2 q) = (s1 s2) q")?;
    }

    #[test]
    fn t3_1_scalar_identity(a in any_quat()) {
        prop_assert_eq!(scale(1.0, &a), a);
    }

    #[test]
    fn t3_1_distributes_over_quaternion_addition(s in real(), a in any_quat(), b in any_quat()) {
        let l = scale(s, &add(&a, &b));
        let r = add(&scale(s, &a), &scale(s, &b));
        close_q(&l, &r, s.abs() * (norm(&a) + norm(&b)), "s (q1 + q2)")?;
    }

    #[test]
    fn t3_1_distributes_over_scalar_addition(s1 in real(), s2 in real(), a in any_quat()) {
        let l = scale(s1 + s2, &a);
        let r = add(&scale(s1, &a), &scale(s2, &a));
        close_q(&l, &r, (s1.abs() + s2.abs()) * norm(&a), "(s1 + s2) q")?;
    }

    #[test]
    fn eq3_2_corrected_every_quaternion_is_xi_plus_yj_plus_zk_plus_w(a in any_quat()) {
        // The specification's eq. 3.2 writes z𝐳; it means z𝐤.
        let (i, j, k) = (quat(1.0, 0.0, 0.0, 0.0), quat(0.0, 1.0, 0.0, 0.0), quat(0.0, 0.0, 1.0, 0.0));
        let c = a.coords;
        let sum = add(
            &add(&scale(c.x, &i), &scale(c.y, &j)),
            &add(&scale(c.z, &k), &scale(c.w, &identity())),
        );
        prop_assert_eq!(sum, a);
    }
}

// ------------------------------------------------ Section 4: vector quaternions

proptest! {
    #![proptest_config(config())]

    #[test]
    fn eq4_2_product_from_dot_and_cross_equals_eq1_3(a in any_quat(), b in any_quat()) {
        let (v1, s1, v2, s2) = (vector_part(&a), scalar_part(&a), vector_part(&b), scalar_part(&b));
        let sc = norm(&a) * norm(&b);
        // Eq. 4.2 with 3-vectors.
        let by_vectors = add(
            &pure(&(v2 * s1 + v1 * s2 + v1.cross(&v2))),
            &scalar(s1 * s2 - v1.dot(&v2)),
        );
        close_q(&mul(&a, &b), &by_vectors, sc, "eq. 4.2 (vectors)")?;
        // Eq. 4.2 with the crate's quaternion dot (eq. 4.4) and cross (eq. 4.5).
        let by_quat_ops = sub(
            &add(
                &add(&pure(&(v2 * s1 + v1 * s2)), &cross_q(&a, &b)),
                &scalar(s1 * s2),
            ),
            &dot_q(&a, &b),
        );
        close_q(&mul(&a, &b), &by_quat_ops, sc, "eq. 4.2 (dot_q, cross_q)")?;
    }

    #[test]
    fn eq4_3_product_of_pure_quaternions_is_cross_minus_dot(u in vec3(), v in vec3()) {
        let (p, q) = (pure(&u), pure(&v));
        let want = add(&pure(&u.cross(&v)), &scalar(-u.dot(&v)));
        close_q(&mul(&p, &q), &want, u.norm() * v.norm(), "v1 ⊗ v2 = (v1 × v2, −v1·v2)")?;
        close_q(&mul(&p, &q), &sub(&cross_q(&p, &q), &dot_q(&p, &q)), u.norm() * v.norm(), "q1×q2 − q1·q2")?;
    }

    #[test]
    fn eq4_4_and_4_5_dot_and_cross_quaternions(a in any_quat(), b in any_quat()) {
        let (v1, v2) = (vector_part(&a), vector_part(&b));
        prop_assert_eq!(dot_q(&a, &b), scalar(v1.dot(&v2)));
        prop_assert_eq!(cross_q(&a, &b), pure(&v1.cross(&v2)));
    }

    #[test]
    fn t4_2_commutator_is_twice_the_cross_product(a in any_quat(), b in any_quat()) {
        let c = commutator(&a, &b);
        let sc = norm(&a) * norm(&b);
        close_q(&c, &scale(2.0, &cross_q(&a, &b)), sc, "q1 q2 − q2 q1 = 2 q1 × q2")?;
        close_q(&c, &sub(&mul(&a, &b), &mul(&b, &a)), sc, "commutator is q1 q2 − q2 q1")?;
        // Corrected eq. 4.7: both products have scalar part s1 s2 − v1·v2 (the
        // specification's "+v1·v2" is a typo), so they cancel exactly (eq. 4.8).
        let s = scalar_part(&a) * scalar_part(&b) - vector_part(&a).dot(&vector_part(&b));
        prop_assert!((scalar_part(&mul(&a, &b)) - s).abs() <= TOL * sc.max(1.0));
        prop_assert!((scalar_part(&mul(&b, &a)) - s).abs() <= TOL * sc.max(1.0));
        prop_assert!(scalar_part(&c).abs() <= TOL * sc.max(1.0));
    }

    #[test]
    fn mul_agrees_with_nalgebra(a in any_quat(), b in any_quat()) {
        // nalgebra's Quaternion stores (i, j, k, w) = (x, y, z, w) and its `*`
        // is the Hamilton product: the same convention as eq. 1.3.
        close_q(&mul(&a, &b), &(a * b), norm(&a) * norm(&b), "quat::mul vs nalgebra *")?;
        prop_assert_eq!(conj(&a), a.conjugate());
        close_q(&add(&a, &b), &(a + b), 0.0, "add vs nalgebra +")?;
        prop_assert!((norm(&a) - a.norm()).abs() <= TOL * norm(&a).max(1.0));
    }
}

// ------------------------------------------------ Theorem 5.1: unit quaternions form a group

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t5_1_unit_quaternions_are_closed_under_product(a in unit_quat(), b in unit_quat()) {
        prop_assert!((norm(&mul(&a, &b)) - 1.0).abs() <= TOL);
    }

    #[test]
    fn t5_1_conjugate_of_a_unit_quaternion_is_its_inverse(a in unit_quat()) {
        prop_assert_eq!(norm(&identity()), 1.0);
        close_q(&mul(&a, &conj(&a)), &identity(), 1.0, "q q* = 1")?;
        close_q(&mul(&conj(&a), &a), &identity(), 1.0, "q* q = 1")?;
        close_q(&inverse(&a).expect("unit"), &conj(&a), 1.0, "q⁻¹ = q*")?;
    }
}

// ------------------------------------------------ Theorem 5.3: rotations

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t5_3_rotation_preserves_the_norm(q in unit_quat(), v in vec3()) {
        let r = rotate(&q, &v);
        prop_assert!((r.norm() - v.norm()).abs() <= TOL * v.norm().max(1.0));
        // ... and the rotated quaternion is pure: q (v,0) q* has scalar part 0.
        let full = mul(&mul(&q, &pure(&v)), &conj(&q));
        prop_assert!(scalar_part(&full).abs() <= TOL * v.norm().max(1.0));
    }

    #[test]
    fn t5_3_rotation_preserves_dot_and_cross_products(q in unit_quat(), u in vec3(), v in vec3()) {
        // Orthogonal (dot) and orientation-preserving (cross): SO(3), not O(3).
        let (ru, rv) = (rotate(&q, &u), rotate(&q, &v));
        let sc = u.norm() * v.norm();
        prop_assert!((ru.dot(&rv) - u.dot(&v)).abs() <= TOL * sc.max(1.0));
        close_v(&ru.cross(&rv), &rotate(&q, &u.cross(&v)), sc, "R(u × v) = Ru × Rv")?;
    }

    #[test]
    fn t5_3_cover_any_vector_reaches_any_other_of_equal_norm(v in vec3(), d in axis()) {
        prop_assume!(v.norm() > 0.1);
        let u = d * v.norm();
        // The half-way construction: q = normalise(v × u, |v||u| + v·u).
        let w = v.norm() * u.norm() + v.dot(&u);
        let q = if w > 1e-6 * v.norm_squared() {
            normalize(&add(&pure(&v.cross(&u)), &scalar(w))).expect("non-zero")
        } else {
            // (Nearly) opposite: a half turn about any axis perpendicular to v.
            let p = v.cross(&Vec3::x()).try_normalize(1e-3).unwrap_or_else(|| v.cross(&Vec3::y()).normalize());
            pure(&p)
        };
        prop_assert!((norm(&q) - 1.0).abs() <= TOL);
        close_v(&rotate(&q, &v), &u, 1e4 * v.norm(), "u = R(q, v)")?;
    }

    #[test]
    fn t5_3_double_cover(q in unit_quat(), v in vec3()) {
        close_v(&rotate(&q, &v), &rotate(&neg(&q), &v), v.norm(), "R(q, v) = R(−q, v)")?;
        prop_assert_eq!(to_matrix(&q), to_matrix(&neg(&q)));
    }

    #[test]
    fn t5_3_closure(a in unit_quat(), b in unit_quat(), v in vec3()) {
        let l = rotate(&a, &rotate(&b, &v));
        let r = rotate(&mul(&a, &b), &v);
        close_v(&l, &r, v.norm(), "R(q1, R(q2, v)) = R(q1 q2, v)")?;
    }

    #[test]
    fn t5_3_identity(v in vec3()) {
        prop_assert_eq!(rotate(&identity(), &v), v);
    }

    #[test]
    fn t5_3_inverse(q in unit_quat(), v in vec3()) {
        close_v(&rotate(&q, &rotate(&conj(&q), &v)), &v, v.norm(), "R(q, R(q*, v)) = v")?;
        close_v(&rotate(&conj(&q), &rotate(&q, &v)), &v, v.norm(), "R(q*, R(q, v)) = v")?;
    }

    #[test]
    fn rotate_agrees_with_nalgebra(q in unit_quat(), v in vec3()) {
        let nq = UnitQuaternion::new_unchecked(q);
        close_v(&rotate(&q, &v), &(nq * v), v.norm(), "rotate vs nalgebra UnitQuaternion * v")?;
    }
}

// ------------------------------------------------ Theorem 5.4: the rotation matrix

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t5_4_matrix_times_v_is_the_rotation(q in unit_quat(), v in vec3()) {
        let m = to_matrix(&q);
        close_v(&(m * v), &rotate(&q, &v), v.norm(), "R v = q v q*")?;
        // Eq. 5.3: its columns are the rotated basis vectors.
        for (c, e) in [Vec3::x(), Vec3::y(), Vec3::z()].iter().enumerate() {
            close_v(&m.column(c).into_owned(), &rotate(&q, e), 1.0, "column = R(q, e)")?;
        }
    }

    #[test]
    fn t5_4_matrix_is_special_orthogonal(q in unit_quat()) {
        let m = to_matrix(&q);
        let e = (m.transpose() * m - Matrix3::identity()).abs().max();
        prop_assert!(e <= TOL, "RᵀR − I = {e:e}");
        let e = (m * m.transpose() - Matrix3::identity()).abs().max();
        prop_assert!(e <= TOL, "RRᵀ − I = {e:e}");
        prop_assert!((m.determinant() - 1.0).abs() <= TOL, "det R = {}", m.determinant());
    }

    #[test]
    fn t5_4_matrix_is_a_homomorphism(a in unit_quat(), b in unit_quat()) {
        let e = (to_matrix(&mul(&a, &b)) - to_matrix(&a) * to_matrix(&b)).abs().max();
        prop_assert!(e <= TOL, "R(q1 q2) − R(q1) R(q2) = {e:e}");
    }

    #[test]
    fn t5_4_matrix_of_a_non_unit_quaternion_is_its_rotation(a in any_quat()) {
        prop_assume!(norm(&a) > 0.1);
        let u = normalize(&a).expect("non-zero");
        let e = (to_matrix(&a) - to_matrix(&u)).abs().max();
        prop_assert!(e <= TOL, "homogeneous form: {e:e}");
    }

    #[test]
    fn to_matrix_agrees_with_nalgebra(q in unit_quat()) {
        let n = UnitQuaternion::new_unchecked(q).to_rotation_matrix();
        let e = (to_matrix(&q) - n.matrix()).abs().max();
        prop_assert!(e <= TOL, "to_matrix vs nalgebra: {e:e}");
    }

    #[test]
    fn from_matrix_inverts_to_matrix(q in unit_quat()) {
        close_q_pm(&from_matrix(&to_matrix(&q)), &q, 1.0, "from_matrix(to_matrix(q)) = ±q")?;
    }

    #[test]
    fn from_matrix_inverts_to_matrix_near_half_turns(n in axis(), d in tiny(), sign in prop::bool::ANY) {
        // Angles π − δ and π + δ (the same family, w of either sign), δ ∈ {0} ∪ [1e-16, 1e-2].
        let angle = if sign { PI - d } else { PI + d };
        let q = axis_angle(&n, angle);
        let got = from_matrix(&to_matrix(&q));
        close_q_pm(&got, &q, 1.0, "near 180°")?;
        prop_assert!((norm(&got) - 1.0).abs() <= TOL);
    }

    #[test]
    fn from_matrix_inverts_to_matrix_near_identity(n in axis(), d in tiny()) {
        // Small angles: the vector part must keep its relative precision.
        let q = axis_angle(&n, d);
        let got = from_matrix(&to_matrix(&q));
        let got = if got.coords.w < 0.0 { neg(&got) } else { got };
        let err_v = (vector_part(&got) - vector_part(&q)).norm();
        prop_assert!(err_v <= 1e-14 * d, "angle {d:e}: {got:?} vs {q:?} (vector part off by {err_v:e})");
        prop_assert!((got.coords.w - q.coords.w).abs() <= 4e-16, "angle {d:e}: {got:?} vs {q:?}");
    }

    #[test]
    fn from_matrix_agrees_with_nalgebra(q in unit_quat()) {
        let r = Rotation3::from_matrix_unchecked(to_matrix(&q));
        let n = UnitQuaternion::from_rotation_matrix(&r);
        close_q_pm(&from_matrix(&to_matrix(&q)), n.quaternion(), 1.0, "from_matrix vs nalgebra")?;
    }
}

// ------------------------------------------------ Euler angles (Z-Y'-X'')

/// Rotation angle between two unit quaternions, as rotations.
fn rot_err(a: &Quat, b: &Quat) -> f64 {
    angle_between(a, b)
}

/// Tolerance for Euler round trips (rad).
const EULER_TOL: f64 = 1e-12;

proptest! {
    #![proptest_config(config())]

    #[test]
    fn euler_round_trip_is_the_same_rotation(q in unit_quat()) {
        let e = to_euler(&q);
        prop_assert!((-FRAC_PI_2..=FRAC_PI_2).contains(&e.pitch), "pitch {}", e.pitch);
        prop_assert!((-PI..=PI).contains(&e.roll) && (-PI..=PI).contains(&e.yaw), "{e:?}");
        let back = from_euler(&e);
        let err = rot_err(&back, &q);
        prop_assert!(err <= EULER_TOL, "{q:?} -> {e:?} -> {back:?}: {err:e} rad");
    }

    #[test]
    fn euler_round_trip_near_and_at_gimbal_lock(
        roll in -PI..PI, yaw in -PI..PI, d in tiny(), up in prop::bool::ANY
    ) {
        // pitch = ±(π/2 − δ), δ ∈ {0} ∪ [1e-16, 1e-2]: at and near gimbal lock.
        let pitch = if up { FRAC_PI_2 - d } else { -FRAC_PI_2 + d };
        let q = from_euler(&Euler { roll, pitch, yaw });
        let e = to_euler(&q);
        prop_assert!((-FRAC_PI_2..=FRAC_PI_2).contains(&e.pitch), "pitch {}", e.pitch);
        prop_assert!((e.pitch - pitch).abs() <= 1e-12, "pitch {} vs {pitch}", e.pitch);
        let back = from_euler(&e);
        let err = rot_err(&back, &q);
        prop_assert!(err <= EULER_TOL, "pitch = {pitch} (δ = {d:e}): {e:?}: {err:e} rad");
    }

    #[test]
    fn euler_from_matrix_product_recovers_the_angles(e in regular_euler()) {
        // Independent oracle: R = Rz(yaw) Ry(pitch) Rx(roll) built by nalgebra.
        let r = rz(e.yaw) * ry(e.pitch) * rx(e.roll);
        let q = from_matrix(&r);
        let got = to_euler(&q);
        prop_assert!((got.roll - e.roll).abs() <= 1e-11, "roll {got:?} vs {e:?}");
        prop_assert!((got.pitch - e.pitch).abs() <= 1e-11, "pitch {got:?} vs {e:?}");
        prop_assert!((got.yaw - e.yaw).abs() <= 1e-11, "yaw {got:?} vs {e:?}");
        // And from_euler builds that same matrix.
        let d = (to_matrix(&from_euler(&e)) - r).abs().max();
        prop_assert!(d <= TOL, "from_euler matrix vs Rz Ry Rx: {d:e}");
    }

    #[test]
    fn euler_pitch_range_is_closed_half_pi(q in unit_quat()) {
        let e = to_euler(&q);
        prop_assert!(e.pitch >= -FRAC_PI_2 && e.pitch <= FRAC_PI_2);
    }
}

// ------------------------------------------------ slerp

proptest! {
    #![proptest_config(config())]

    #[test]
    fn slerp_endpoints(a in unit_quat(), b in unit_quat()) {
        close_q(&slerp(&a, &b, 0.0), &a, 1.0, "slerp(a, b, 0) = a")?;
        let end = slerp(&a, &b, 1.0);
        prop_assert!(rot_err(&end, &b) <= 1e-12, "slerp(a, b, 1) = ±b: {end:?} vs {b:?}");
    }

    #[test]
    fn slerp_has_constant_angular_speed(a in unit_quat(), b in unit_quat(), t1 in 0.0f64..1.0, t2 in 0.0f64..1.0) {
        let total = rot_err(&a, &b);
        // acos of a dot product close to ±1 loses digits: scale the tolerance.
        let tol = 1e-10;
        let at = |t: f64| slerp(&a, &b, t);
        prop_assert!((rot_err(&a, &at(t1)) - t1 * total).abs() <= tol, "from a at {t1}");
        prop_assert!((rot_err(&at(t1), &b) - (1.0 - t1) * total).abs() <= tol, "to b at {t1}");
        prop_assert!((rot_err(&at(t1), &at(t2)) - (t2 - t1).abs() * total).abs() <= tol, "between {t1} and {t2}");
    }

    #[test]
    fn slerp_takes_the_shortest_path(a in unit_quat(), b in unit_quat(), t in 0.0f64..1.0) {
        // −b is the same rotation as b; slerp must give the same rotations.
        let p = slerp(&a, &b, t);
        let m = slerp(&a, &neg(&b), t);
        prop_assert!(rot_err(&p, &m) <= 1e-12, "antipodal second input: {p:?} vs {m:?}");
        // The path never leaves a's hemisphere and the rotation angle to b
        // (≤ π) shrinks: the short way round.
        prop_assert!(a.coords.dot(&p.coords) >= -1e-15);
        prop_assert!(rot_err(&a, &p) <= rot_err(&a, &b) + 1e-12);
    }

    #[test]
    fn slerp_of_nearly_equal_inputs(a in unit_quat(), n in axis(), d in tiny(), t in 0.0f64..1.0) {
        // b = a rotated by δ ∈ {0} ∪ [1e-16, 1e-2] rad; the answer is a rotated by tδ.
        let b = mul(&a, &from_rotation_vector(&(n * d)));
        let got = slerp(&a, &b, t);
        let want = mul(&a, &from_rotation_vector(&(n * (t * d))));
        prop_assert!(got.coords.iter().all(|c| c.is_finite()));
        let err = (got.coords - want.coords).norm();
        // Below ~9e-5 rad slerp switches to normalised lerp, whose deviation from
        // the arc is O(δ³) ≈ 1e-14 at the switch: the tolerance is absolute there.
        prop_assert!(err <= 1e-12 * d + 1e-14, "δ = {d:e}, t = {t}: {got:?} vs {want:?} ({err:e})");
    }

    #[test]
    fn slerp_never_returns_nan(a in unit_quat(), b in unit_quat(), t in -1.0f64..2.0) {
        for other in [b, neg(&b), a, neg(&a)] {
            let s = slerp(&a, &other, t);
            prop_assert!(s.coords.iter().all(|c| c.is_finite()), "{a:?} {other:?} {t}: {s:?}");
            prop_assert!((norm(&s) - 1.0).abs() <= 1e-12);
        }
    }

    #[test]
    fn slerp_agrees_with_nalgebra(a in unit_quat(), b in unit_quat(), t in 0.0f64..1.0) {
        let (na, nb) = (UnitQuaternion::new_unchecked(a), UnitQuaternion::new_unchecked(b));
        if let Some(n) = na.try_slerp(&nb, t, 1e-9) {
            prop_assert!(rot_err(&slerp(&a, &b, t), n.quaternion()) <= 1e-10);
        }
    }
}

// ------------------------------------------------ exp and log

proptest! {
    #![proptest_config(config())]

    #[test]
    fn exp_of_log_is_the_identity(a in any_quat()) {
        prop_assume!(norm(&a) > 1e-3);
        close_q(&exp(&log(&a)), &a, norm(&a) * 10.0, "exp(log q) = q")?;
    }

    #[test]
    fn log_of_exp_is_the_identity_below_pi(n in axis(), angle in 0.0f64..(PI - 1e-3), s in -5.0f64..5.0) {
        let p = add(&pure(&(n * angle)), &scalar(s));
        close_q(&log(&exp(&p)), &p, 1.0 + s.abs() + angle, "log(exp p) = p for |v| < π")?;
    }

    #[test]
    fn exp_of_a_sum_of_commuting_quaternions_is_the_product(n in axis(), a1 in -3.0f64..3.0, a2 in -3.0f64..3.0, s1 in -2.0f64..2.0, s2 in -2.0f64..2.0) {
        // Parallel vector parts commute, so exp(p1 + p2) = exp(p1) exp(p2).
        let p1 = add(&pure(&(n * a1)), &scalar(s1));
        let p2 = add(&pure(&(n * a2)), &scalar(s2));
        let l = exp(&add(&p1, &p2));
        close_q(&l, &mul(&exp(&p1), &exp(&p2)), norm(&l) * 10.0, "exp(p1 + p2)")?;
    }

    #[test]
    fn exp_and_log_agree_with_nalgebra(a in any_quat()) {
        prop_assume!(norm(&a) > 1e-3);
        close_q(&exp(&a), &a.exp(), norm(&exp(&a)) * 10.0, "exp vs nalgebra")?;
        close_q(&log(&a), &a.ln(), 10.0, "log vs nalgebra ln")?;
    }

    #[test]
    fn rotation_vector_is_half_the_exponent(phi in vec3()) {
        close_q(&from_rotation_vector(&phi), &exp(&scale(0.5, &pure(&phi))), 1.0, "exp(½ (φ, 0))")?;
        let n = UnitQuaternion::from_scaled_axis(phi);
        close_q(&from_rotation_vector(&phi), n.quaternion(), 1.0, "from_scaled_axis")?;
    }

    #[test]
    fn rotation_vector_round_trip(n in axis(), angle in 0.0f64..(PI - 1e-6)) {
        let phi = n * angle;
        let q = from_rotation_vector(&phi);
        close_v(&to_rotation_vector(&q), &phi, 10.0, "to_rotation_vector(from_rotation_vector(φ))")?;
        // The sign of q does not matter (double cover).
        close_v(&to_rotation_vector(&neg(&q)), &phi, 10.0, "to_rotation_vector(−q)")?;
        // Rotating by φ about φ's own axis leaves the axis fixed, and the angle is |φ|.
        close_v(&rotate(&q, &n), &n, 1.0, "axis is fixed")?;
        prop_assert!((angle_between(&identity(), &q) - angle).abs() <= 1e-12);
    }

    #[test]
    fn rotation_vector_above_pi_comes_back_the_short_way(n in axis(), angle in (PI + 1e-6)..(2.0 * PI - 1e-6)) {
        let q = from_rotation_vector(&(n * angle));
        let back = to_rotation_vector(&q);
        close_v(&back, &(-n * (2.0 * PI - angle)), 10.0, "angle 2π − |φ| about −φ̂")?;
    }

    #[test]
    fn small_angles_keep_their_relative_precision(n in axis(), e in -12.0f64..-6.0) {
        // Rotation vectors of 1e-12 .. 1e-6 rad.
        let d = 10f64.powf(e);
        let phi = n * d;
        let q = from_rotation_vector(&phi);
        // (sin(|φ|/2) φ̂, cos(|φ|/2)); sin(x) = x to 1e-13 relative here.
        let half = n * (0.5 * d).sin();
        prop_assert!((vector_part(&q) - half).norm() <= 1e-15 * d, "vector part {q:?}");
        prop_assert_eq!(scalar_part(&q), (0.5 * d).cos());
        let back = to_rotation_vector(&q);
        prop_assert!((back - phi).norm() <= 1e-15 * d, "round trip {back:?} vs {phi:?}");
        let l = log(&q);
        prop_assert!((vector_part(&l) - phi * 0.5).norm() <= 1e-15 * d, "log q = (φ/2, 0): {l:?}");
        prop_assert!((angle_between(&identity(), &q) - d).abs() <= 1e-15 * d);
        // The matrix, against Rodrigues' formula I + sin d K + 2 sin²(d/2) K²
        // (K = [φ̂]×): off-diagonals to full relative precision, not just ~1e-16.
        let m = to_matrix(&q);
        let kx = n.cross_matrix();
        let s2 = (0.5 * d).sin();
        let rod = Matrix3::identity() + kx * d.sin() + kx * kx * (2.0 * s2 * s2);
        for r in 0..3 {
            for c in 0..3 {
                let tol = if r == c { 2e-16 } else { 1e-14 * d };
                prop_assert!((m[(r, c)] - rod[(r, c)]).abs() <= tol, "R[{r}][{c}] = {:e} vs {:e}", m[(r, c)], rod[(r, c)]);
            }
        }
    }

    #[test]
    fn tiny_rotations_compose_by_bch(a in axis(), b in axis(), e in -9.0f64..-6.0) {
        // exp(½a) exp(½b) = exp(½(a + b + ½ a×b + O(|a|³))): the product of two
        // tiny rotations keeps the leading terms to relative precision.
        let d = 10f64.powf(e);
        let (pa, pb) = (a * d, b * d);
        let got = to_rotation_vector(&mul(&from_rotation_vector(&pa), &from_rotation_vector(&pb)));
        let want = pa + pb + pa.cross(&pb) * 0.5;
        prop_assert!((got - want).norm() <= 1e-14 * d + d * d * d, "{got:?} vs {want:?}");
    }
}

// ------------------------------------------------ Theorem 5.5 and eqs. 5.9–5.16: kinematics

/// Fourth-order central difference of a quaternion-valued function.
fn dq_dt(f: impl Fn(f64) -> Quat, t: f64) -> Quat {
    let h = 1e-3;
    let c = (f(t - 2.0 * h).coords - f(t + 2.0 * h).coords
        + (f(t + h).coords - f(t - h).coords) * 8.0)
        / (12.0 * h);
    Quat::from(c)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn t5_5_world_rate_kinematics(q0 in unit_quat(), w in vec3(), t in -1.0f64..1.0) {
        // Constant world-frame rate ω: q(t) = exp(½ ω t) ⊗ q0, and q̇ = ½ (ω, 0) ⊗ q (eq. 5.4).
        let w = w * 0.3;
        let f = |s: f64| mul(&from_rotation_vector(&(w * s)), &q0);
        let q = f(t);
        let qd = dq_dt(f, t);
        let want = scale(0.5, &mul(&pure(&w), &q));
        prop_assert!((qd.coords - want.coords).norm() <= 1e-9, "{qd:?} vs {want:?}");
        // Eq. 5.9: q̇ ⊗ q* is pure; eq. 5.13: 2 q̇ ⊗ q* = (ω, 0).
        let u = mul(&qd, &conj(&q));
        prop_assert!(scalar_part(&u).abs() <= 1e-9);
        prop_assert!((vector_part(&u) * 2.0 - w).norm() <= 1e-9);
        // Transport (eq. 5.6): a vector fixed in the body moves as ω × v' in the world.
        let vb = Vec3::new(0.3, -1.2, 0.7);
        let h = 1e-4;
        let vdot = (rotate(&f(t + h), &vb) - rotate(&f(t - h), &vb)) / (2.0 * h);
        prop_assert!((vdot - w.cross(&rotate(&q, &vb))).norm() <= 1e-6);
    }

    #[test]
    fn body_rate_kinematics(q0 in unit_quat(), w in vec3(), t in -1.0f64..1.0) {
        // The contract's body-frame form: q(t) = q0 ⊗ exp(½ ω t), q̇ = ½ q ⊗ (ω, 0).
        let w = w * 0.3;
        let f = |s: f64| mul(&q0, &from_rotation_vector(&(w * s)));
        let qd = dq_dt(f, t);
        let want = scale(0.5, &mul(&f(t), &pure(&w)));
        prop_assert!((qd.coords - want.coords).norm() <= 1e-9, "{qd:?} vs {want:?}");
    }

    #[test]
    fn eq5_15_and_5_16_single_steps(q0 in unit_quat(), w in vec3(), dt_ms in 1u64..50) {
        use orient_core::integrate::PropagatorConfig;
        use orient_core::{GyroFrame, Integrator, Propagator};
        let dt = dt_ms as f64 * 1e-3;
        let w = w * 0.5;
        for frame in [GyroFrame::Body, GyroFrame::World] {
            let side = |a: &Quat, b: &Quat| match frame {
                GyroFrame::Body => mul(a, b),
                GyroFrame::World => mul(b, a),
            };
            for integrator in [Integrator::Euler, Integrator::Exp] {
                let mut p = Propagator::new(q0, PropagatorConfig { integrator, frame, max_gap_ns: u64::MAX });
                p.step(1_000, w).expect("first sample");
                p.step(1_000 + dt_ms * 1_000_000, w).expect("second sample");
                let want = match integrator {
                    // Eq. 5.15 then renormalise: q + ½ q ⊗ ω dt (ω on the left for world rates).
                    Integrator::Euler => normalize(&add(&q0, &scale(0.5 * dt, &side(&q0, &pure(&w))))).expect("≥ 1"),
                    // Eq. 5.16: exp(½ ω dt) on the side the frame calls for.
                    _ => side(&q0, &exp(&scale(0.5 * dt, &pure(&w)))),
                };
                close_q(&p.attitude(), &want, 1.0, &format!("{integrator:?} {frame:?}"))?;
            }
        }
    }
}

// ------------------------------------------------ the specification's worked identities

/// Concrete-number checks of the specification's own identities.
mod worked_identities {
    use super::*;

    fn i() -> Quat {
        quat(1.0, 0.0, 0.0, 0.0)
    }
    fn j() -> Quat {
        quat(0.0, 1.0, 0.0, 0.0)
    }
    fn k() -> Quat {
        quat(0.0, 0.0, 1.0, 0.0)
    }
    fn minus_one() -> Quat {
        quat(0.0, 0.0, 0.0, -1.0)
    }

    #[test]
    fn theorem_3_3_squares_and_triple_product_are_minus_one() {
        assert_eq!(mul(&i(), &i()), minus_one());
        assert_eq!(mul(&j(), &j()), minus_one());
        assert_eq!(mul(&k(), &k()), minus_one());
        assert_eq!(mul(&mul(&i(), &j()), &k()), minus_one());
        assert_eq!(mul(&i(), &mul(&j(), &k())), minus_one());
    }

    #[test]
    fn theorem_3_3_cyclic_products() {
        assert_eq!(mul(&i(), &j()), k(), "ij = k");
        assert_eq!(mul(&j(), &k()), i(), "jk = i");
        assert_eq!(mul(&k(), &i()), j(), "ki = j");
        assert_eq!(mul(&j(), &i()), neg(&k()), "ji = −k");
        assert_eq!(mul(&k(), &j()), neg(&i()), "kj = −i");
        assert_eq!(mul(&i(), &k()), neg(&j()), "ik = −j");
        // 1 is the identity on each basis element.
        for e in [i(), j(), k(), identity()] {
            assert_eq!(mul(&identity(), &e), e);
            assert_eq!(mul(&e, &identity()), e);
        }
    }

    #[test]
    fn eq1_3_worked_product() {
        // (1,2,3,4) ⊗ (5,6,7,8), by hand from eq. 1.3:
        // x = 4·5 + 1·8 + 2·7 − 3·6 = 24,  y = 4·6 − 1·7 + 2·8 + 3·5 = 48,
        // z = 4·7 + 1·6 − 2·5 + 3·8 = 48,  w = 4·8 − 1·5 − 2·6 − 3·7 = −6.
        let a = quat(1.0, 2.0, 3.0, 4.0);
        let b = quat(5.0, 6.0, 7.0, 8.0);
        assert_eq!(mul(&a, &b), quat(24.0, 48.0, 48.0, -6.0));
        assert_eq!(a * b, quat(24.0, 48.0, 48.0, -6.0), "nalgebra agrees");
        // The other order differs by the commutator 2 (v1 × v2, 0) = 2 (−4, 8, −4, 0).
        assert_eq!(mul(&b, &a), quat(32.0, 32.0, 56.0, -6.0));
        assert_eq!(commutator(&a, &b), quat(-8.0, 16.0, -8.0, 0.0));
        assert_eq!(scale(2.0, &cross_q(&a, &b)), quat(-8.0, 16.0, -8.0, 0.0));
        // Theorem 1.8: ‖q1 q2‖² = 5220 = 30 · 174 = ‖q1‖² ‖q2‖².
        assert_eq!(orient_core::quat::norm_squared(&mul(&a, &b)), 5220.0);
        assert_eq!(
            orient_core::quat::norm_squared(&a) * orient_core::quat::norm_squared(&b),
            5220.0
        );
    }

    #[test]
    fn definitions_1_2_1_7_2_1_2_2_3_2_with_numbers() {
        let a = quat(1.0, 2.0, 3.0, 4.0);
        assert_eq!(
            add(&a, &quat(5.0, 6.0, 7.0, 8.0)),
            quat(6.0, 8.0, 10.0, 12.0)
        );
        assert_eq!(conj(&a), quat(-1.0, -2.0, -3.0, 4.0));
        assert_eq!(scale(2.0, &a), quat(2.0, 4.0, 6.0, 8.0));
        assert_eq!(mul(&scalar(2.0), &a), quat(2.0, 4.0, 6.0, 8.0));
        assert_eq!(add(&scalar(3.0), &a), quat(1.0, 2.0, 3.0, 7.0));
        // Eq. 3.2 (corrected: z𝐤, not z𝐳): 1𝐢 + 2𝐣 + 3𝐤 + 4·𝟏.
        let sum = add(
            &add(&scale(1.0, &i()), &scale(2.0, &j())),
            &add(&scale(3.0, &k()), &scale(4.0, &identity())),
        );
        assert_eq!(sum, a);
        // Theorem 1.5: q⁻¹ = q*/‖q‖² = (−1, −2, −3, 4)/30; the zero quaternion has none.
        let inv = inverse(&a).expect("non-zero");
        assert!((inv.coords - quat(-1.0, -2.0, -3.0, 4.0).coords / 30.0).norm() < 1e-16);
        assert_eq!(inverse(&quat(0.0, 0.0, 0.0, 0.0)), None);
    }

    #[test]
    fn eq4_7_typo_the_dot_term_is_negative() {
        // i ⊗ i = (i × i, −i·i) = −1 (eq. 4.3). The specification's eq. 4.7 writes
        // the cross term of q1 ⊗ q2 as (v1 × v2, +v1·v2), which would give +1.
        let ii = mul(&i(), &i());
        assert_eq!(ii, minus_one());
        let as_written_in_4_7 = quat(0.0, 0.0, 0.0, 1.0);
        assert_ne!(ii, as_written_in_4_7);
        // Eq. 4.2 / 4.3 with numbers: (1,2,3,0) ⊗ (4,5,6,0) = ((−3, 6, −3), −32).
        let p = mul(&quat(1.0, 2.0, 3.0, 0.0), &quat(4.0, 5.0, 6.0, 0.0));
        assert_eq!(p, quat(-3.0, 6.0, -3.0, -32.0));
    }

    #[test]
    fn theorem_4_2_commutator_of_basis_elements() {
        assert_eq!(commutator(&i(), &j()), scale(2.0, &k()), "ij − ji = 2k");
        assert_eq!(commutator(&j(), &k()), scale(2.0, &i()));
        assert_eq!(commutator(&k(), &i()), scale(2.0, &j()));
        assert_eq!(commutator(&i(), &i()), quat(0.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn theorem_5_4_quarter_turn_about_z() {
        let (s, c) = (std::f64::consts::FRAC_PI_4).sin_cos();
        let q = quat(0.0, 0.0, s, c);
        let m = to_matrix(&q);
        let want = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        assert!((m - want).abs().max() < 1e-15, "{m}");
        assert!((rotate(&q, &Vec3::x()) - Vec3::y()).norm() < 1e-15, "x → y");
        assert!(
            (rotate(&q, &Vec3::y()) + Vec3::x()).norm() < 1e-15,
            "y → −x"
        );
        assert_eq!(rotate(&q, &Vec3::z()), Vec3::z());
        // A half turn about x: (1, 0, 0, 0) = i maps y → −y, z → −z.
        assert_eq!(rotate(&i(), &Vec3::y()), -Vec3::y());
        assert_eq!(rotate(&i(), &Vec3::z()), -Vec3::z());
        assert_eq!(
            to_matrix(&i()),
            Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
        );
        assert_eq!(from_matrix(&to_matrix(&i())), i(), "exact half turn");
    }

    #[test]
    fn theorem_5_3_cover_for_opposite_vectors() {
        // v and −v: a half turn about any perpendicular axis maps one to the other.
        let v = Vec3::new(0.0, 0.0, 2.0);
        assert_eq!(rotate(&i(), &v), -v);
        assert_eq!(rotate(&j(), &v), -v);
    }

    #[test]
    fn euler_angles_of_known_rotations() {
        let (s, c) = (std::f64::consts::FRAC_PI_4).sin_cos();
        let yaw90 = to_euler(&quat(0.0, 0.0, s, c));
        assert!(
            (yaw90.yaw - FRAC_PI_2).abs() < 1e-15
                && yaw90.roll.abs() < 1e-15
                && yaw90.pitch.abs() < 1e-15,
            "{yaw90:?}"
        );
        let pitch90 = to_euler(&quat(0.0, s, 0.0, c));
        assert!((pitch90.pitch - FRAC_PI_2).abs() < 1e-15, "{pitch90:?}");
        assert_eq!(pitch90.roll, 0.0, "gimbal lock: roll reported as 0");
        // Gimbal lock keeps the rotation: Rz(0.5) Ry(π/2) Rx(0.3) = Rz(0.2) Ry(π/2).
        let q = from_euler(&Euler {
            roll: 0.3,
            pitch: FRAC_PI_2,
            yaw: 0.5,
        });
        let e = to_euler(&q);
        assert_eq!(e.roll, 0.0);
        assert!((e.yaw - 0.2).abs() < 1e-12, "{e:?}");
        assert!(angle_between(&from_euler(&e), &q) < 1e-15);
        let q = from_euler(&Euler {
            roll: 0.3,
            pitch: -FRAC_PI_2,
            yaw: 0.5,
        });
        let e = to_euler(&q);
        assert!(
            (e.yaw - 0.8).abs() < 1e-12,
            "pitch −π/2: yaw + roll = 0.8, {e:?}"
        );
        assert!(angle_between(&from_euler(&e), &q) < 1e-15);
    }

    #[test]
    fn slerp_halfway_between_identity_and_a_quarter_turn() {
        let (s, c) = (std::f64::consts::FRAC_PI_4).sin_cos();
        let h = slerp(&identity(), &quat(0.0, 0.0, s, c), 0.5);
        let (s8, c8) = (std::f64::consts::PI / 8.0).sin_cos();
        assert!(
            (h.coords - quat(0.0, 0.0, s8, c8).coords).norm() < 1e-15,
            "{h:?}"
        );
        // Antipodal input: −q is the same quarter turn; slerp goes the short way.
        let h2 = slerp(&identity(), &quat(0.0, 0.0, -s, -c), 0.5);
        assert!((h2.coords - h.coords).norm() < 1e-15, "{h2:?}");
        // Opposite quaternions as inputs (the same rotation): no NaN.
        let z = slerp(&identity(), &minus_one(), 0.3);
        assert_eq!(z, identity());
    }

    #[test]
    fn exp_and_log_of_known_values() {
        // exp((π/2) i) = i (Euler's formula in the i direction); log(i) = (π/2) i.
        let e = exp(&quat(FRAC_PI_2, 0.0, 0.0, 0.0));
        assert!((e.coords - i().coords).norm() < 1e-16, "{e:?}");
        let l = log(&i());
        assert!(
            (l.coords - quat(FRAC_PI_2, 0.0, 0.0, 0.0).coords).norm() < 1e-15,
            "{l:?}"
        );
        // exp of a scalar is the real exponential; log(1) = 0.
        assert!((exp(&scalar(1.0)).coords.w - std::f64::consts::E).abs() < 1e-15);
        assert_eq!(log(&identity()), quat(0.0, 0.0, 0.0, 0.0));
        // A 1e-9 rad rotation vector: exactly half of it in the vector part.
        let q = from_rotation_vector(&Vec3::new(1e-9, 0.0, 0.0));
        assert_eq!(q, quat(5e-10, 0.0, 0.0, 1.0));
        assert_eq!(to_rotation_vector(&q), Vec3::new(1e-9, 0.0, 0.0));
        let axis = Unit::new_normalize(Vector3::new(1.0, 0.0, 0.0));
        let n = UnitQuaternion::from_axis_angle(&axis, 1e-9);
        assert_eq!(*n.quaternion(), q, "nalgebra agrees");
    }
}

/// `normalize` over the whole f64 range (issue #14, item 4): every finite
/// non-zero quaternion becomes unit to rounding, with its direction kept;
/// zero and non-finite ones have none. Components are drawn from every bit
/// pattern (so subnormals, 1e±308, ±0 all occur) and from mixes of scales.
mod normalize_whole_range {
    use super::*;

    /// Any finite f64 (every exponent equally likely, subnormals and ±0 included).
    fn any_finite() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<u64>()
                .prop_map(f64::from_bits)
                .prop_filter("finite", |x| x.is_finite()),
            Just(0.0),
            Just(-0.0),
            Just(f64::MIN_POSITIVE),
            Just(5e-324),
            Just(f64::MAX),
            Just(-f64::MAX),
        ]
    }

    /// Checks `r = normalize(q)`: unit to a few ulps, each component with the
    /// sign of `q`'s, zero where `q`'s is, and `r ∝ q`.
    fn check_unit_and_parallel(q: &Quat) -> Result<(), TestCaseError> {
        let r = normalize(q);
        prop_assert!(r.is_some(), "{q:?} is finite and non-zero");
        let r = r.unwrap();
        let n = r.coords.norm();
        prop_assert!(
            (n - 1.0).abs() <= 4.0 * f64::EPSILON,
            "‖{r:?}‖ = {n} for {q:?}"
        );
        // The largest component of q, and the ratios to it (|ratio| ≤ 1, so
        // nothing overflows): r_j = ratio_j · r_k, to rounding (the ratio
        // itself may be subnormal, hence the absolute term).
        let k = (0..4)
            .max_by(|&a, &b| q.coords[a].abs().total_cmp(&q.coords[b].abs()))
            .unwrap();
        for j in 0..4 {
            let (qj, rj) = (q.coords[j], r.coords[j]);
            // A zero stays zero; a component too small next to the largest
            // may underflow to zero, never change sign.
            prop_assert!(
                qj != 0.0 || rj == 0.0,
                "zero kept at {}: {:?} -> {:?}",
                j,
                q,
                r
            );
            if rj != 0.0 {
                prop_assert_eq!(qj.is_sign_negative(), rj.is_sign_negative());
            }
            let want = qj / q.coords[k] * r.coords[k];
            prop_assert!(
                (rj - want).abs() <= 8.0 * f64::EPSILON * rj.abs() + 1e-300,
                "component {j}: {rj} vs {want} for {q:?}"
            );
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 4096, ..config() })]

        #[test]
        fn every_finite_nonzero_quaternion_becomes_unit(
            x in any_finite(), y in any_finite(), z in any_finite(), w in any_finite()
        ) {
            let q = quat(x, y, z, w);
            if [x, y, z, w].iter().all(|c| *c == 0.0) {
                prop_assert!(normalize(&q).is_none());
            } else {
                check_unit_and_parallel(&q)?;
            }
        }

        #[test]
        fn one_scale_for_all_components_whatever_the_scale(
            u in unit_quat(), e in -1074i32..=1023
        ) {
            // u · 2^e: the same direction at every binary scale (exact where
            // the components stay normal); `normalize` gives it back.
            let q = scaled(&u, pow2(e));
            if q.coords.iter().any(|c| *c != 0.0) && q.coords.iter().all(|c| c.is_finite()) {
                check_unit_and_parallel(&q)?;
            }
        }

        #[test]
        fn non_finite_components_have_no_direction(
            x in any_finite(), y in any_finite(), z in any_finite(),
            bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
            at in 0usize..4
        ) {
            let mut c = [x, y, z, 1.0];
            c[at] = bad;
            prop_assert!(normalize(&quat(c[0], c[1], c[2], c[3])).is_none());
        }
    }

    /// `2^e` exactly, for every exponent an f64 has (subnormals included).
    fn pow2(e: i32) -> f64 {
        if e >= -1022 {
            f64::from_bits(((e + 1023) as u64) << 52)
        } else {
            f64::from_bits(1u64 << (e + 1074))
        }
    }

    /// `s · u`, component by component.
    fn scaled(u: &Quat, s: f64) -> Quat {
        quat(
            u.coords.x * s,
            u.coords.y * s,
            u.coords.z * s,
            u.coords.w * s,
        )
    }

    /// The cases the issue reported, by value.
    #[test]
    fn regression_initial_attitude_under_and_overflow() {
        for c in [
            [1e200, 0.0, 0.0, 0.0],
            [1e-200, 1e-200, 0.0, 0.0],
            [5e-324, 0.0, 0.0, 0.0],
            [1e-160, 0.0, 0.0, 0.0],
            [f64::MAX, f64::MAX, f64::MAX, f64::MAX],
            [5e-324, 5e-324, 5e-324, 5e-324],
        ] {
            let r = normalize(&quat(c[0], c[1], c[2], c[3])).expect("a direction");
            assert!(
                (r.coords.norm() - 1.0).abs() <= 4.0 * f64::EPSILON,
                "{c:?} -> {r:?}"
            );
        }
        assert_eq!(
            normalize(&quat(1e-160, 0.0, 0.0, 0.0)),
            Some(quat(1.0, 0.0, 0.0, 0.0))
        );
        let h = normalize(&quat(1e-200, 1e-200, 0.0, 0.0)).unwrap();
        assert!((h.coords.x - std::f64::consts::FRAC_1_SQRT_2).abs() <= f64::EPSILON);
        assert_eq!(h.coords.x, h.coords.y);
    }
}
