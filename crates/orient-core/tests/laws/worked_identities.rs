//! Concrete-number checks of the specification's own identities.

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
