//! `normalize` over the whole f64 range (issue #14, item 4): every finite
//! non-zero quaternion becomes unit to rounding, with its direction kept;
//! zero and non-finite ones have none. Components are drawn from every bit
//! pattern (so subnormals, 1e±308, ±0 all occur) and from mixes of scales.
//! And it is idempotent: what is already unit to rounding (any result of
//! `normalize`, also moved by an ulp per component) comes back bit for bit.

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

proptest! {
    #![proptest_config(ProptestConfig { cases: 4096, ..config() })]

    #[test]
    fn a_normalized_quaternion_comes_back_bit_for_bit(
        x in any_finite(), y in any_finite(), z in any_finite(), w in any_finite()
    ) {
        if let Some(r) = normalize(&quat(x, y, z, w)) {
            let again = normalize(&r);
            prop_assert!(again.is_some());
            prop_assert_eq!(bits(&again.unwrap()), bits(&r), "{:?}", r);
        }
    }

    #[test]
    fn a_unit_quaternion_of_any_scale_is_a_fixed_point_once_normalized(
        u in unit_quat(), e in -1074i32..=1023
    ) {
        let q = scaled(&u, pow2(e));
        if let Some(r) = normalize(&q) {
            prop_assert_eq!(bits(&normalize(&r).unwrap()), bits(&r));
        }
    }

    #[test]
    fn an_ulp_away_from_a_unit_quaternion_is_still_unit(
        u in unit_quat(), steps in proptest::array::uniform4(-1i64..=1)
    ) {
        // Each component moved by at most one ulp: still unit to rounding,
        // so it comes back unchanged (not pulled back to `u`).
        let c: Vec<f64> = (0..4).map(|k| ulp_step(u.coords[k], steps[k])).collect();
        let q = quat(c[0], c[1], c[2], c[3]);
        prop_assert_eq!(bits(&normalize(&q).unwrap()), bits(&q));
    }
}

/// The components' bit patterns (so `-0.0` and `0.0` differ).
fn bits(q: &Quat) -> [u64; 4] {
    [q.coords.x, q.coords.y, q.coords.z, q.coords.w].map(f64::to_bits)
}

/// `x` moved by `k` ulps away from zero (`k > 0`) or towards it (`k < 0`).
fn ulp_step(x: f64, k: i64) -> f64 {
    if x == 0.0 {
        return x;
    }
    f64::from_bits(x.to_bits().wrapping_add_signed(k))
}

/// The replayed `initial_attitude` of `tests/system/replay.rs`: the PUT
/// normalises it, the replay PUTs the stored value, which must not move.
#[test]
fn the_replayed_initial_attitude_is_stored_as_it_was() {
    let once = normalize(&quat(0.1, 0.2, 0.3, 0.9)).unwrap();
    assert_eq!(bits(&normalize(&once).unwrap()), bits(&once));
    // And the direction was really normalised the first time.
    assert!((once.coords.norm() - 1.0).abs() <= 2.0 * f64::EPSILON);
    assert_ne!(bits(&once), bits(&quat(0.1, 0.2, 0.3, 0.9)));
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
