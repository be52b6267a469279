//! Accuracy of the integrators on trajectories with analytic answers:
//! constant rate (closed form), the coning benchmark (instant and mean-rate
//! samples), world-frame rates, gaps.

use orient_core::integrate::{PropagatorConfig, integrate};
use orient_core::quat::{Quat, Vec3, mul, quat};
use orient_core::rotation::{angle_between, from_rotation_vector};
use orient_core::{GyroFrame, Integrator, Propagator, RateSample, StepOutcome};
use orient_testkit::*;

const ALL: [Integrator; 3] = [Integrator::Euler, Integrator::Exp, Integrator::Coning];

fn cfg(integrator: Integrator, frame: GyroFrame) -> PropagatorConfig {
    PropagatorConfig {
        integrator,
        frame,
        max_gap_ns: u64::MAX,
    }
}

/// Integrates the coning motion sampled at `times` from the true start and
/// returns the final attitude error (rad).
fn coning_error(integrator: Integrator, times: &[u64]) -> f64 {
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    let samples: Vec<(u64, Vec3)> = times
        .iter()
        .map(|&t| (t, coning_body_rate(om, beta, t as f64 * 1e-9)))
        .collect();
    let q0 = coning_attitude(om, beta, 0.0);
    let q = integrate(q0, cfg(integrator, GyroFrame::Body), &samples);
    let t_end = *times.last().unwrap() as f64 * 1e-9;
    angle_between(&q, &coning_attitude(om, beta, t_end))
}

fn check_coning(integrator: Integrator, hz: f64, jitter: f64, max_err: f64, min_err: f64) {
    let times = sample_times(hz, 60.0, jitter, 7);
    let err = coning_error(integrator, &times);
    assert!(
        err < max_err && err >= min_err,
        "{integrator:?} at {hz} Hz, jitter {jitter}: error {err:e} rad, expected in [{min_err:e}, {max_err:e})"
    );
}

#[test]
fn coning_closed_form_rate_matches_numeric_derivative() {
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    for &t in &[0.0, 0.13, 0.5, 7.77] {
        let a = coning_body_rate(om, beta, t);
        let n = numeric_body_rate(|s| coning_attitude(om, beta, s), t);
        assert!((a - n).norm() < 1e-8, "t={t}: closed {a:?} numeric {n:?}");
    }
}

#[test]
fn coning_benchmark_uniform_100hz() {
    // The contract's bounds: coning < 1e-5 rad; exp and euler about 1.9e-3.
    check_coning(Integrator::Coning, 100.0, 0.0, 1e-5, 0.0);
    check_coning(Integrator::Exp, 100.0, 0.0, 2.2e-3, 1.6e-3);
    check_coning(Integrator::Euler, 100.0, 0.0, 2.2e-3, 1.6e-3);
}

#[test]
fn coning_benchmark_jittered_100hz() {
    for seed in [1, 2, 3] {
        let times = sample_times(100.0, 60.0, 0.2, seed);
        let err = coning_error(Integrator::Coning, &times);
        assert!(
            err < 2e-5,
            "seed {seed}: coning error {err:e} rad with ±20 % jitter"
        );
        let err = coning_error(Integrator::Exp, &times);
        assert!(
            err > 1e-3,
            "seed {seed}: exp error {err:e} should show the coning drift"
        );
    }
}

/// The coning motion's exact mean body rate over `(t0, t1]` (s): the closed
/// form of `∫ ω_b` (see `coning_body_rate`) divided by the interval.
fn coning_mean_rate(om: f64, beta: f64, t0: f64, t1: f64) -> Vec3 {
    let (sb, cb) = beta.sin_cos();
    let h = t1 - t0;
    Vec3::new(
        sb * ((om * t1).cos() - (om * t0).cos()),
        sb * ((om * t1).sin() - (om * t0).sin()),
        om * (cb - 1.0) * h,
    ) / h
}

/// The coning benchmark with each sample the exact mean rate over its
/// interval (`rate_sample: mean`); the first sample's interval is taken as
/// the nominal one before it.
fn mean_coning_error(integrator: Integrator, frame_world: bool, times: &[u64]) -> f64 {
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    let q0 = coning_attitude(om, beta, 0.0);
    let frame = if frame_world {
        GyroFrame::World
    } else {
        GyroFrame::Body
    };
    let mut p = Propagator::new(q0, cfg(integrator, frame));
    let s = |t: u64| t as f64 * 1e-9;
    for (k, &t) in times.iter().enumerate() {
        let t0 = if k == 0 { s(t) - 0.01 } else { s(times[k - 1]) };
        let mut w = coning_mean_rate(om, beta, t0, s(t));
        if frame_world {
            // The mean world rate over the interval, by 8-point Gauss–Legendre
            // per 1/8 of it (the world rate is R(t) ω_b(t)).
            w = mean_world_rate(om, beta, t0, s(t));
        }
        p.step_sampled(t, w, RateSample::Mean).unwrap();
    }
    let t_end = s(*times.last().unwrap());
    angle_between(&p.attitude(), &coning_attitude(om, beta, t_end))
}

fn mean_world_rate(om: f64, beta: f64, t0: f64, t1: f64) -> Vec3 {
    // Gauss–Legendre 4-point nodes/weights on [−1, 1], over 8 sub-intervals.
    let (x, wt) = (
        [
            -0.861_136_311_594_052_6,
            -0.339_981_043_584_856_3,
            0.339_981_043_584_856_3,
            0.861_136_311_594_052_6,
        ],
        [
            0.347_854_845_137_453_9,
            0.652_145_154_862_546_1,
            0.652_145_154_862_546_1,
            0.347_854_845_137_453_9,
        ],
    );
    let n = 8;
    let hs = (t1 - t0) / n as f64;
    let mut acc = Vec3::zeros();
    for j in 0..n {
        let c = t0 + (j as f64 + 0.5) * hs;
        for i in 0..4 {
            let t = c + 0.5 * hs * x[i];
            let wb = coning_body_rate(om, beta, t);
            let ww = orient_core::rotation::rotate(&coning_attitude(om, beta, t), &wb);
            acc += ww * (0.5 * hs * wt[i]);
        }
    }
    acc / (t1 - t0)
}

#[test]
fn mean_rate_coning_benchmark_100hz_with_jitter() {
    // Contract v1.1: coning with `mean` < 2e-5 rad, also with ±20 % jitter;
    // exp about 3.7e-3.
    for (seed, jitter) in [(1, 0.0), (2, 0.2), (3, 0.2), (4, 0.2)] {
        let times = sample_times(100.0, 60.0, jitter, seed);
        for world in [false, true] {
            let err = mean_coning_error(Integrator::Coning, world, &times);
            assert!(
                err < 2e-5,
                "seed {seed} world {world}: coning/mean error {err:e} rad"
            );
            let err = mean_coning_error(Integrator::Exp, world, &times);
            assert!(
                (3.0e-3..4.5e-3).contains(&err),
                "seed {seed} world {world}: exp/mean error {err:e} rad, expected about 3.7e-3"
            );
        }
    }
}

#[test]
fn mean_rate_leaves_euler_and_exp_unchanged() {
    let times = sample_times(100.0, 5.0, 0.2, 9);
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    for integrator in [Integrator::Euler, Integrator::Exp] {
        let mut a = Propagator::new(quat(0.0, 0.0, 0.0, 1.0), cfg(integrator, GyroFrame::Body));
        let mut b = a.clone();
        for &t in &times {
            let w = coning_body_rate(om, beta, t as f64 * 1e-9);
            a.step(t, w).unwrap();
            b.step_sampled(t, w, RateSample::Mean).unwrap();
        }
        assert_eq!(a.attitude(), b.attitude(), "{integrator:?}");
    }
}

#[test]
fn coning_benchmark_1khz() {
    check_coning(Integrator::Coning, 1000.0, 0.0, 1e-8, 0.0);
    check_coning(Integrator::Exp, 1000.0, 0.0, 3e-4, 1e-5);
}

#[test]
fn constant_rate_matches_closed_form() {
    // q(t) = q0 ⊗ exp(½ ω t) for a body rate held constant.
    let q0 = orient_core::quat::normalize(&quat(0.1, -0.3, 0.2, 0.9)).unwrap();
    let w = Vec3::new(0.7, -1.3, 2.1);
    for hz in [100.0, 1000.0] {
        let times = sample_times(hz, 10.0, 0.2, 11);
        let samples: Vec<(u64, Vec3)> = times.iter().map(|&t| (t, w)).collect();
        let t_end = *times.last().unwrap() as f64 * 1e-9;
        let truth = mul(&q0, &from_rotation_vector(&(w * t_end)));
        for integ in ALL {
            let q = integrate(q0, cfg(integ, GyroFrame::Body), &samples);
            let err = angle_between(&q, &truth);
            let tol = if integ == Integrator::Euler {
                0.1
            } else {
                1e-12 * (hz / 100.0) * 10.0
            };
            assert!(err < tol, "{integ:?} {hz} Hz: {err:e}");
        }
        // exp and coning agree with each other to 1e-12 per the contract.
        let a = integrate(q0, cfg(Integrator::Exp, GyroFrame::Body), &samples);
        let b = integrate(q0, cfg(Integrator::Coning, GyroFrame::Body), &samples);
        assert!(
            (a.coords - b.coords).norm() < 1e-12,
            "exp {a:?} coning {b:?}"
        );
    }
}

#[test]
fn world_frame_rate_multiplies_on_the_left() {
    // The coning motion's world-frame rate is R ω_b; integrating it with
    // gyro_frame = world must give the same trajectory.
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    let times = sample_times(100.0, 20.0, 0.2, 5);
    let samples: Vec<(u64, Vec3)> = times
        .iter()
        .map(|&t| {
            let s = t as f64 * 1e-9;
            let q = coning_attitude(om, beta, s);
            (
                t,
                orient_core::rotation::rotate(&q, &coning_body_rate(om, beta, s)),
            )
        })
        .collect();
    let t_end = *times.last().unwrap() as f64 * 1e-9;
    let truth = coning_attitude(om, beta, t_end);
    let q0 = coning_attitude(om, beta, 0.0);
    let err = angle_between(
        &integrate(q0, cfg(Integrator::Coning, GyroFrame::World), &samples),
        &truth,
    );
    assert!(err < 1e-5, "world-frame coning error {err:e}");
    // Using the body formula on world rates is wrong: the check can fail.
    let wrong = angle_between(
        &integrate(q0, cfg(Integrator::Coning, GyroFrame::Body), &samples),
        &truth,
    );
    assert!(
        wrong > 1e-3,
        "body formula on world rates should be off, got {wrong:e}"
    );
    for integ in [Integrator::Euler, Integrator::Exp] {
        let err = angle_between(
            &integrate(q0, cfg(integ, GyroFrame::World), &samples),
            &truth,
        );
        assert!(err < 2e-2, "{integ:?} world: {err:e}");
    }
}

#[test]
fn first_sample_only_sets_the_clock_and_gaps_hold() {
    let q0 = quat(0.0, 0.0, 0.0, 1.0);
    let mut p = Propagator::new(
        q0,
        PropagatorConfig {
            integrator: Integrator::Coning,
            frame: GyroFrame::Body,
            max_gap_ns: 1_000_000_000,
        },
    );
    let w = Vec3::new(0.0, 0.0, 1.0);
    assert_eq!(p.step(5_000, w), Ok(StepOutcome::Started));
    assert_eq!(p.attitude(), q0);
    assert_eq!(p.body_angular_acceleration(), Vec3::zeros());
    assert_eq!(p.step(5_000 + 500_000_000, w), Ok(StepOutcome::Integrated));
    let held = p.attitude();
    assert!((angle_between(&held, &from_rotation_vector(&(w * 0.5)))) < 1e-12);
    // A 2 s gap: attitude held, clock restarted.
    let t_gap = 5_000 + 2_500_000_000;
    assert_eq!(p.step(t_gap, w * 3.0), Ok(StepOutcome::Gap));
    assert_eq!(p.attitude(), held);
    assert_eq!(p.last_t_ns(), Some(t_gap));
    assert_eq!(
        p.body_angular_acceleration(),
        Vec3::zeros(),
        "one sample since restart"
    );
    // Non-increasing time is refused and changes nothing.
    let before = p.clone();
    assert!(p.step(t_gap, w).is_err());
    assert!(p.step(t_gap - 1, w).is_err());
    assert_eq!(p, before);
}

#[test]
fn sign_is_never_flipped_over_many_turns() {
    // Ten full turns: w goes negative (q and −q are the same rotation); the
    // integrator must follow continuously rather than flip to w ≥ 0.
    let w = Vec3::new(0.0, 0.0, 2.0 * std::f64::consts::PI);
    let mut p = Propagator::new(
        quat(0.0, 0.0, 0.0, 1.0),
        cfg(Integrator::Coning, GyroFrame::Body),
    );
    let mut prev: Quat = p.attitude();
    for k in 0..=1000u64 {
        p.step(k * 10_000_000, w).unwrap();
        let q = p.attitude();
        assert!(prev.coords.dot(&q.coords) > 0.99, "jump at step {k}");
        assert!((q.norm() - 1.0).abs() < 1e-15, "norm {} at {k}", q.norm());
        prev = q;
    }
    // After 10 s at 1 turn/s the quaternion is +1 (an even number of turns).
    assert!((p.attitude().coords.w - 1.0).abs() < 1e-9);
}

#[test]
fn angular_acceleration_is_exact_for_linear_ramp() {
    let w0 = Vec3::new(0.2, -0.1, 0.5);
    let a = Vec3::new(0.3, 1.5, -0.7);
    for frame in [GyroFrame::Body, GyroFrame::World] {
        let mut p = Propagator::new(quat(0.2, 0.1, -0.3, 0.9), cfg(Integrator::Coning, frame));
        let times = sample_times(200.0, 1.0, 0.2, 3);
        for (i, &t) in times.iter().enumerate() {
            p.step(t, w0 + a * (t as f64 * 1e-9)).unwrap();
            let got = p.body_angular_acceleration();
            let want = match frame {
                GyroFrame::Body => a,
                GyroFrame::World => {
                    orient_core::rotation::rotate(&orient_core::quat::conj(&p.attitude()), &a)
                }
            };
            if i == 0 {
                assert_eq!(got, Vec3::zeros());
            } else {
                assert!(
                    (got - want).norm() < 1e-7 * (1.0 + a.norm()),
                    "{frame:?} sample {i}: {got:?} vs {want:?}"
                );
            }
        }
    }
}

#[test]
fn every_step_is_renormalised_to_rounding() {
    // Large and small steps, every integrator and frame: the fast Newton
    // renormalisation must leave |q| = 1 to rounding, like q / |q| would.
    let mut rng = SplitMix(99);
    for integrator in ALL {
        for frame in [GyroFrame::Body, GyroFrame::World] {
            let mut p = Propagator::new(quat(0.3, -0.2, 0.1, 0.9), cfg(integrator, frame));
            let mut t = 0u64;
            for k in 0..5000 {
                // dt from 10 µs to 20 ms, |ω| up to ~60 rad/s: ε = ¼|ω|²dt² spans 1e-12 .. 0.4.
                let dt = (10_000.0 * 2000f64.powf(0.5 + 0.5 * rng.symmetric())) as u64;
                t += dt.max(1);
                let w = Vec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * 35.0;
                p.step(t, w).unwrap();
                let n = p.attitude().norm();
                assert!(
                    (n - 1.0).abs() <= 4.0 * f64::EPSILON,
                    "{integrator:?} {frame:?} step {k}: |q| - 1 = {:e}",
                    n - 1.0
                );
            }
        }
    }
}
