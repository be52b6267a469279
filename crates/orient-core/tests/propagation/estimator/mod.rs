//! The estimator (`orient_core::estimate`): the `gyro` mode is the v1
//! propagation bit for bit, state round trips continue bit for bit, bias at
//! rest, `imu`/`marg` on synthetic motion with known truth, robustness, and
//! the accuracy bounds on the BROAD recordings (`broad.rs`).

mod broad;
mod robust;

use orient_core::integrate::PropagatorConfig;
use orient_core::quat::{Quat, Vec3, conj, identity, mul, quat};
use orient_core::rotation::{angle_between, from_rotation_vector, rotate};
use orient_core::{
    Estimator, EstimatorConfig, EstimatorKind, GyroFrame, ImuSample, Integrator, Propagator,
    RateSample,
};
use orient_testkit::SplitMix;

pub(crate) use orient_testkit::broad::default_config as config;

#[test]
fn gyro_mode_is_the_propagator_bit_for_bit() {
    let mut rng = SplitMix(42);
    for integrator in [Integrator::Euler, Integrator::Exp, Integrator::Coning] {
        for frame in [GyroFrame::Body, GyroFrame::World] {
            let pc = PropagatorConfig {
                integrator,
                frame,
                max_gap_ns: 50_000_000,
            };
            let q0 = orient_core::quat::normalize(&quat(0.1, -0.2, 0.3, 0.9)).unwrap();
            let mut p = Propagator::new(q0, pc);
            let mut e = Estimator::new(EstimatorConfig {
                kind: EstimatorKind::Gyro,
                propagator: pc,
                rate_sample: RateSample::Instant,
                gyro_bias: Vec3::zeros(),
                estimate_bias: false,
                initial_attitude: Some(q0),
            });
            let mut t = 0u64;
            for _ in 0..5000 {
                // Random intervals (some gaps), random rates, random acc/mag (ignored).
                t += 1 + (rng.next_u64() % 60_000_000);
                let w = Vec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * 20.0;
                let acc = Some(Vec3::new(rng.symmetric(), rng.symmetric(), 9.81));
                let a = p.step(t, w);
                let b = e.step(&ImuSample {
                    t_ns: t,
                    gyro: w,
                    acc,
                    mag: None,
                });
                assert_eq!(a, b);
                assert_eq!(
                    p.attitude().coords,
                    e.attitude().coords,
                    "{integrator:?} {frame:?}"
                );
                assert_eq!(p.body_rate(), e.body_rate());
                assert_eq!(p.body_angular_acceleration(), e.body_angular_acceleration());
            }
            // A refused sample changes nothing, and the error is the propagator's.
            assert_eq!(
                p.step(t, Vec3::zeros()),
                e.step(&ImuSample {
                    t_ns: t,
                    gyro: Vec3::zeros(),
                    acc: None,
                    mag: None
                })
            );
            let v = e.view();
            assert_eq!(v.orientation_covariance, None);
            assert_eq!(v.gyro_bias_sigma, None);
            assert!(!v.rest && !v.mag_disturbed);
        }
    }
}

/// A smooth, rich motion (body → world) and its body rate by central difference.
pub(crate) fn motion(t: f64) -> Quat {
    let a = from_rotation_vector(&Vec3::new(
        0.6 * (0.7 * t).sin(),
        0.5 * (0.45 * t).cos() - 0.5,
        0.0,
    ));
    let yaw = from_rotation_vector(&Vec3::new(0.0, 0.0, 1.3 * (0.21 * t).sin() + 0.3 * t));
    mul(&yaw, &a)
}

pub(crate) fn motion_rate(t: f64) -> Vec3 {
    orient_testkit::numeric_body_rate(motion, t)
}

pub(crate) const MAG_WORLD: Vec3 = Vec3::new(0.0, 20.0, -40.0);

/// Samples of `motion` (held still where `still`), 200 Hz, with a gyro bias,
/// exact acc (gravity only) and mag. The rate of sample k is the rate at its
/// instant; at 200 Hz the difference from the interval mean is negligible here.
pub(crate) fn synthetic(
    duration_s: f64,
    bias: Vec3,
    still: impl Fn(f64) -> bool,
) -> Vec<(ImuSample, Quat)> {
    let mut out = Vec::new();
    let n = (duration_s * 200.0) as u64;
    // The motion's own clock runs only while moving, so the truth is continuous.
    let mut tm = 0.0;
    for k in 0..=n {
        let t = k as f64 / 200.0;
        let (q, w) = if still(t) {
            (motion(tm), Vec3::zeros())
        } else {
            tm += if k == 0 { 0.0 } else { 1.0 / 200.0 };
            (motion(tm), motion_rate(tm))
        };
        let c = conj(&q);
        out.push((
            ImuSample {
                t_ns: k * 5_000_000,
                gyro: w + bias,
                acc: Some(rotate(&c, &Vec3::new(0.0, 0.0, 9.81))),
                mag: Some(rotate(&c, &MAG_WORLD)),
            },
            q,
        ));
    }
    out
}

#[test]
fn gyro_bias_is_estimated_at_rest() {
    let bias = Vec3::new(0.01, -0.02, 0.015); // about 1 °/s
    let data = synthetic(10.0, bias, |_| true);
    let mut e = Estimator::new(config(EstimatorKind::Gyro, true));
    for (s, _) in &data {
        e.step(s).unwrap();
    }
    let v = e.view();
    assert!(v.rest, "a still gyro is rest");
    assert!(
        (v.gyro_bias - bias).amax() < 2e-4,
        "bias {:?} vs {bias:?}",
        v.gyro_bias
    );
    let sigma = v.gyro_bias_sigma.unwrap();
    assert!(sigma > 0.0 && sigma < 1e-3, "sigma {sigma}");
    assert!(
        e.body_rate().amax() < 3e-4,
        "the reported rate is bias-corrected"
    );
    // Without estimation the same stream keeps the configured bias and drifts.
    let mut plain = Estimator::new(config(EstimatorKind::Gyro, false));
    for (s, _) in &data {
        plain.step(s).unwrap();
    }
    assert_eq!(plain.view().gyro_bias, Vec3::zeros());
    assert!(angle_between(&plain.attitude(), &identity()) > 0.2);
    assert!(angle_between(&e.attitude(), &identity()) < 0.05);
}

fn run(kind: EstimatorKind, data: &[(ImuSample, Quat)]) -> Estimator {
    let mut e = Estimator::new(config(kind, true));
    for (s, _) in data {
        e.step(s).unwrap();
    }
    e
}

/// Inclination part of the error `q_est ⊗ q_true⁻¹` (rad).
fn inclination_error(est: &Quat, truth: &Quat) -> f64 {
    let d = mul(est, &conj(truth));
    let (w, z) = (d.coords.w, d.coords.z);
    2.0 * (w * w + z * z).sqrt().min(1.0).acos()
}

#[test]
fn imu_starts_level_from_the_first_acc_sample_with_yaw_zero() {
    let data = synthetic(0.01, Vec3::zeros(), |_| true);
    let mut e = Estimator::new(config(EstimatorKind::Imu, true));
    e.step(&data[0].0).unwrap();
    let q = e.attitude();
    assert!(inclination_error(&q, &data[0].1) < 1e-9);
    assert!(orient_core::rotation::to_euler(&q).yaw.abs() < 1e-12);
}

#[test]
fn marg_starts_from_the_first_acc_and_mag_sample() {
    let data = synthetic(0.01, Vec3::zeros(), |_| true);
    let mut e = Estimator::new(config(EstimatorKind::Marg, true));
    e.step(&data[0].0).unwrap();
    assert!(angle_between(&e.attitude(), &data[0].1) < 1e-9);
}

#[test]
fn imu_and_marg_track_a_biased_gyro_in_motion() {
    // 5 s rest, then 120 s of motion: the bias (about 0.6 °/s) is found and
    // the attitude follows the truth.
    let bias = Vec3::new(0.008, -0.01, 0.006);
    let data = synthetic(125.0, bias, |t| t < 5.0);
    for kind in [EstimatorKind::Imu, EstimatorKind::Marg] {
        let e = run(kind, &data);
        let truth = data.last().unwrap().1;
        let incl = inclination_error(&e.attitude(), &truth);
        assert!(
            incl < 0.3f64.to_radians(),
            "{kind:?}: inclination error {} deg",
            incl.to_degrees()
        );
        let b = e.view().gyro_bias;
        assert!(
            (b - bias).amax() < 0.1f64.to_radians(),
            "{kind:?}: bias {b:?} vs {bias:?}"
        );
        if kind == EstimatorKind::Marg {
            let err = angle_between(&e.attitude(), &truth);
            assert!(
                err < 0.5f64.to_radians(),
                "marg: error {} deg",
                err.to_degrees()
            );
            assert!(!e.view().mag_disturbed);
        }
    }
}

#[test]
fn initial_attitude_is_taken_as_exact() {
    let data = synthetic(20.0, Vec3::zeros(), |_| false);
    let q0 = data[0].1;
    for kind in [EstimatorKind::Imu, EstimatorKind::Marg] {
        let mut c = config(kind, true);
        c.initial_attitude = Some(q0);
        let mut e = Estimator::new(c);
        e.step(&data[0].0).unwrap();
        assert_eq!(e.attitude(), q0, "{kind:?}");
        let p = e.view().orientation_covariance.unwrap();
        assert!(p.iter().all(|&x| x == 0.0), "{kind:?}: exact start: {p:?}");
        for (s, _) in &data[1..] {
            e.step(s).unwrap();
        }
        let err = angle_between(&e.attitude(), &data.last().unwrap().1);
        assert!(
            err < 0.2f64.to_radians(),
            "{kind:?}: {} deg",
            err.to_degrees()
        );
    }
}

#[test]
fn an_accelerometer_reading_gravity_off_standard_is_not_taken_for_motion() {
    // At rest a real accelerometer reads its own gravity (scale and local g:
    // BROAD's read 9.82-9.91 m/s²). After a minute, the inclination variance
    // is that of a sensor reading 9.81, not one inflated by a linear
    // acceleration of 0.15 m/s² that is not there.
    let at_rest = |g: f64| {
        let mut e = Estimator::new(config(EstimatorKind::Imu, true));
        for k in 0..200 * 120u64 {
            e.step(&ImuSample {
                t_ns: k * 5_000_000,
                gyro: Vec3::zeros(),
                acc: Some(Vec3::new(0.0, 0.0, g)),
                mag: None,
            })
            .unwrap();
        }
        e.view().orientation_covariance.unwrap()[0]
    };
    let (standard, low) = (at_rest(9.81), at_rest(9.66));
    assert!(
        low < 1.1 * standard,
        "inclination variance {low} at 9.66 m/s² vs {standard} at 9.81"
    );
}

#[test]
fn imu_heading_variance_grows_and_marg_stays_bounded() {
    let data = synthetic(60.0, Vec3::new(0.005, 0.0, -0.004), |t| t < 2.0);
    let mut imu = Estimator::new(config(EstimatorKind::Imu, true));
    let mut marg = Estimator::new(config(EstimatorKind::Marg, true));
    let mut last_h = 0.0;
    for (i, (s, _)) in data.iter().enumerate() {
        imu.step(s).unwrap();
        marg.step(s).unwrap();
        let h = imu.view().orientation_covariance.unwrap()[8];
        assert!(h >= last_h, "imu heading variance shrank at sample {i}");
        last_h = h;
    }
    let pm = marg.view().orientation_covariance.unwrap();
    assert!(last_h > 2.0 * pm[8], "imu {last_h} vs marg {}", pm[8]);
}

#[test]
fn state_round_trip_continues_bit_for_bit() {
    let data = synthetic(40.0, Vec3::new(0.01, 0.0, -0.01), |t| {
        t < 3.0 || (20.0..23.0).contains(&t)
    });
    for kind in [EstimatorKind::Gyro, EstimatorKind::Imu, EstimatorKind::Marg] {
        for split in [1, 2, 150, 700, 4100] {
            let c = config(kind, true);
            let mut a = Estimator::new(c);
            for (s, _) in &data[..split] {
                a.step(s).unwrap();
            }
            let mut b = Estimator::restore(c, &a.state());
            assert_eq!(a.state(), b.state(), "{kind:?} split {split}");
            for (s, _) in &data[split..] {
                a.step(s).unwrap();
                b.step(s).unwrap();
                assert_eq!(
                    a.attitude().coords,
                    b.attitude().coords,
                    "{kind:?} split {split}"
                );
                assert_eq!(a.view(), b.view());
            }
            assert_eq!(a.state(), b.state());
        }
    }
}

#[test]
fn a_state_saved_before_the_newest_parts_restores_with_them_started_again() {
    // The newest parts of the filter's layout are its last: the bias's
    // motion low-passes (a flag, then 16 numbers), the accelerometer's learnt
    // gravity, then the scale factor's sensitivities (3 × 3 numbers). A state
    // saved without them keeps everything else; the low-passes start again
    // at the next sample, the gravity is learnt again, the sensitivities
    // start at 0.
    const SCALE: usize = 9;
    const LP_AND_GRAVITY: usize = 18;
    let data = synthetic(10.0, Vec3::new(0.01, 0.0, -0.01), |t| t < 3.0);
    let c = config(EstimatorKind::Imu, true);
    let mut a = Estimator::new(c);
    for (s, _) in &data[..1500] {
        a.step(s).unwrap();
    }
    let full = a.state();
    let n = full.filter.len();
    let (lp, gravity) = (n - SCALE - LP_AND_GRAVITY, n - SCALE - 1);
    assert_eq!(
        full.filter[lp], 1.0,
        "the low-passes run after 1,500 samples"
    );
    let g = full.filter[gravity];
    assert!((g - 9.81).abs() < 0.01, "learnt gravity {g}");
    assert!(
        full.filter[n - SCALE..].iter().any(|v| v.abs() > 0.1),
        "the body turned: sensitivities {:?}",
        &full.filter[n - SCALE..]
    );

    // Saved before the sensitivities: all else as it was.
    let mut old = full.clone();
    old.filter.truncate(n - SCALE);
    let b = Estimator::restore(c, &old);
    let mut expected = full.filter.clone();
    expected[n - SCALE..].fill(0.0);
    assert_eq!(b.state().filter, expected);
    assert_eq!(b.state().propagator, full.propagator);

    // Saved before the low-passes.
    let mut old = full.clone();
    old.filter.truncate(lp);
    let mut b = Estimator::restore(c, &old);
    let mut expected = full.filter.clone();
    expected[lp..].fill(0.0);
    assert_eq!(b.state().filter, expected);
    b.step(&data[1500].0).unwrap();
    let after = b.state().filter;
    assert_eq!(after[lp], 1.0, "started again");
    assert!(
        (after[gravity] - 9.81).abs() < 0.01,
        "gravity {}",
        after[gravity]
    );
    // A low-pass state that is not finite is foreign: the filter's start
    // values (the propagation is restored as it was).
    let mut bad = full.clone();
    bad.filter[lp + 8] = f64::NAN;
    let restored = Estimator::restore(c, &bad).state();
    assert_eq!(restored.filter, Estimator::new(c).state().filter);
    assert_eq!(restored.propagator, full.propagator);
}

/// A level body turning about the vertical at `rate(t)` (rad/s), 200 Hz,
/// gravity only on the accelerometer and a magnetometer that turns with it.
fn turning(duration_s: f64, rate: impl Fn(f64) -> f64) -> Vec<ImuSample> {
    let mut yaw = 0.0;
    (0..=(duration_s * 200.0) as u64)
        .map(|k| {
            let w = rate(k as f64 / 200.0);
            let c = conj(&from_rotation_vector(&Vec3::new(0.0, 0.0, yaw)));
            yaw += w / 200.0;
            ImuSample {
                t_ns: k * 5_000_000,
                gyro: Vec3::new(0.0, 0.0, w),
                acc: Some(Vec3::new(0.0, 0.0, 9.81)),
                mag: Some(rotate(&c, &MAG_WORLD)),
            }
        })
        .collect()
}

#[test]
fn a_scale_factor_error_follows_the_net_rotation_not_the_angle_turned() {
    // After a rest that learns the bias, the same 80 rad turned in 40 s,
    // once one way (a vehicle circling) and once back and forth: a gyro's scale-factor error turns the heading by
    // its fraction of the *net* rotation, so only the first one's heading
    // variance grows with it. A model that charged the angle turned would
    // give both the same.
    let heading_var = |kind, data: &[ImuSample]| {
        let mut e = Estimator::new(config(kind, true));
        for s in data {
            e.step(s).unwrap();
        }
        e.view().orientation_covariance.unwrap()[8]
    };
    let one_way = turning(45.0, |t| if t < 5.0 { 0.0 } else { 2.0 });
    let back_and_forth = turning(45.0, |t| {
        if t < 5.0 {
            0.0
        } else if ((t / 2.0) as u64).is_multiple_of(2) {
            2.0
        } else {
            -2.0
        }
    });
    let (a, b) = (
        heading_var(EstimatorKind::Imu, &one_way),
        heading_var(EstimatorKind::Imu, &back_and_forth),
    );
    assert!(
        a > 4.0 * b,
        "imu heading variance {a} one way vs {b} back and forth"
    );
    // The magnetometer's corrections take it away again.
    let m = heading_var(EstimatorKind::Marg, &one_way);
    assert!(m < a / 10.0, "marg {m} vs imu {a}, one way");
}

#[test]
fn foreign_or_empty_filter_state_restores_the_start_values() {
    let c = config(EstimatorKind::Marg, true);
    let fresh = Estimator::new(c);
    for filter in [vec![], vec![1.0, 2.0], vec![f64::NAN; 200]] {
        let st = orient_core::EstimatorState {
            propagator: fresh.state().propagator,
            filter,
        };
        let r = Estimator::restore(c, &st);
        assert_eq!(r.state(), fresh.state());
    }
}

#[test]
fn marg_rejects_a_magnetic_disturbance_and_recovers_from_a_wrong_heading() {
    let data = synthetic(200.0, Vec3::zeros(), |t| t < 3.0);
    // 1. A magnet near the sensor for 10 s (a field of twice the earth's, fixed
    // in the world): flagged, and the heading stays good.
    let mut e = Estimator::new(config(EstimatorKind::Marg, true));
    let mut flagged = 0;
    for (k, (s, q)) in data.iter().enumerate().take(12_000) {
        let t = k as f64 / 200.0;
        let mut s = *s;
        if (30.0..40.0).contains(&t) {
            let extra = rotate(&conj(q), &Vec3::new(60.0, 30.0, 10.0));
            s.mag = s.mag.map(|m| m + extra);
            flagged += usize::from(e.view().mag_disturbed);
        }
        e.step(&s).unwrap();
        if (30.0..45.0).contains(&t) {
            let err = angle_between(&e.attitude(), q);
            assert!(
                err < 1.5f64.to_radians(),
                "t {t}: {} deg during the disturbance",
                err.to_degrees()
            );
        }
    }
    assert!(
        flagged > 1500,
        "disturbance flagged on {flagged} of 2000 samples"
    );
    // 2. A start heading 90° off, given as exact: the magnetometer wins in the end.
    let mut c = config(EstimatorKind::Marg, true);
    c.initial_attitude = Some(mul(
        &from_rotation_vector(&Vec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)),
        &data[0].1,
    ));
    let mut e = Estimator::new(c);
    for (s, _) in &data {
        e.step(s).unwrap();
    }
    let err = angle_between(&e.attitude(), &data.last().unwrap().1);
    assert!(
        err < 1f64.to_radians(),
        "after 200 s: {} deg",
        err.to_degrees()
    );
}

#[test]
fn marg_finds_a_magnet_fixed_on_the_body_and_keeps_the_heading() {
    // A magnet on the body from 20 s to 140 s: a constant offset of 40 % of
    // the earth field in body coordinates (hard iron). The field's norm then
    // swings with the orientation, so the norm and dip check alone rejects
    // it for a minute and then corrects towards a heading that is off by
    // up to ~25° (17° measured here without the fit); with the offset
    // fitted, the corrected field keeps the heading within a few degrees
    // (3.0° measured).
    let data = synthetic(180.0, Vec3::zeros(), |t| t < 3.0);
    let offset = Vec3::new(6.0, -12.0, 14.0);
    let mut e = Estimator::new(config(EstimatorKind::Marg, true));
    let (mut worst, mut flagged) = (0.0f64, 0);
    for (k, (s, q)) in data.iter().enumerate() {
        let t = k as f64 / 200.0;
        let mut s = *s;
        if (20.0..140.0).contains(&t) {
            s.mag = s.mag.map(|m| m + offset);
            flagged += usize::from(e.view().mag_disturbed);
        }
        e.step(&s).unwrap();
        if (100.0..140.0).contains(&t) {
            worst = worst.max(angle_between(&e.attitude(), q));
        }
    }
    assert!(
        worst < 4f64.to_radians(),
        "heading error up to {} deg with the magnet on",
        worst.to_degrees()
    );
    assert!(
        flagged > 20_000,
        "magnet flagged on {flagged} of 24000 samples"
    );
}

#[test]
fn an_estimator_is_a_fixed_size_value() {
    // No heap: its whole state is inline (ARCHITECTURE.md states the size).
    let size = std::mem::size_of::<Estimator>();
    eprintln!("size_of::<Estimator>() = {size} bytes");
    assert!(size <= 1320, "{size} bytes");
}

#[test]
fn world_frame_rates_give_the_same_estimate() {
    // The same motion with the gyro rates in world coordinates (ω_w = R ω_b).
    let data = synthetic(60.0, Vec3::zeros(), |t| t < 2.0);
    for kind in [EstimatorKind::Imu, EstimatorKind::Marg] {
        let mut body = Estimator::new(config(kind, true));
        let mut c = config(kind, true);
        c.propagator.frame = GyroFrame::World;
        let mut world = Estimator::new(c);
        for (s, q) in &data {
            body.step(s).unwrap();
            let mut w = *s;
            w.gyro = rotate(q, &s.gyro);
            world.step(&w).unwrap();
        }
        let truth = data.last().unwrap().1;
        let (eb, ew) = (
            angle_between(&body.attitude(), &truth),
            angle_between(&world.attitude(), &truth),
        );
        assert!(
            ew < 0.3f64.to_radians(),
            "{kind:?}: world-frame error {} deg (body {})",
            ew.to_degrees(),
            eb.to_degrees()
        );
    }
}
