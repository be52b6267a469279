//! Rotations: Theorems 5.3 and 5.4, Euler angles, slerp, exp and log.

use super::*;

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
