//! The algebra of quaternions: Theorems 1.4–1.8, sections 2–4, Theorem 5.1.

use super::*;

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
