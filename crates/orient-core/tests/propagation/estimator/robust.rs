//! Robustness (property tests): whatever the sensors do — zero accelerometer,
//! zero or constant magnetometer, never moving, spinning fast, saturating,
//! irregular clocks, missing acc/mag — the estimate stays finite and unit,
//! the covariance symmetric positive semi-definite and finite, nothing panics.

use super::config;
use orient_core::quat::{Vec3, norm};
use orient_core::{Estimator, EstimatorKind, GyroFrame, ImuSample, Integrator, RateSample};
use proptest::prelude::*;

/// One sensor behaviour for a stretch of samples.
#[derive(Debug, Clone)]
enum Behaviour {
    Still,
    Spin(f64),
    Random,
    ZeroAcc,
    ZeroMag,
    ConstantMag,
    Saturated,
    NoAccNoMag,
}

fn behaviour() -> impl Strategy<Value = Behaviour> {
    prop_oneof![
        Just(Behaviour::Still),
        (-200.0..200.0f64).prop_map(Behaviour::Spin),
        Just(Behaviour::Random),
        Just(Behaviour::ZeroAcc),
        Just(Behaviour::ZeroMag),
        Just(Behaviour::ConstantMag),
        Just(Behaviour::Saturated),
        Just(Behaviour::NoAccNoMag),
    ]
}

fn vec3(r: &[f64], scale: f64) -> Vec3 {
    Vec3::new(r[0], r[1], r[2]) * scale
}

fn check(e: &Estimator) -> Result<(), TestCaseError> {
    let q = e.attitude();
    prop_assert!(q.coords.iter().all(|x| x.is_finite()), "{q:?}");
    prop_assert!((norm(&q) - 1.0).abs() < 1e-9, "norm {}", norm(&q));
    let v = e.view();
    prop_assert!(v.gyro_bias.iter().all(|x| x.is_finite()));
    if let Some(s) = v.gyro_bias_sigma {
        prop_assert!(s.is_finite() && s >= 0.0);
    }
    if let Some(p) = v.orientation_covariance {
        let m = nalgebra::Matrix3::from_row_slice(&p);
        prop_assert!(p.iter().all(|x| x.is_finite()), "{p:?}");
        prop_assert!((m - m.transpose()).amax() == 0.0, "not symmetric: {p:?}");
        let ev = m.symmetric_eigenvalues();
        prop_assert!(ev.iter().all(|&x| x >= -1e-15), "not PSD: {ev:?}");
    }
    prop_assert!(e.body_rate().iter().all(|x| x.is_finite()));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn estimate_stays_finite_unit_and_psd(
        kind in prop_oneof![Just(EstimatorKind::Gyro), Just(EstimatorKind::Imu), Just(EstimatorKind::Marg)],
        estimate_bias in any::<bool>(),
        world in any::<bool>(),
        instant in any::<bool>(),
        integrator in prop_oneof![Just(Integrator::Euler), Just(Integrator::Exp), Just(Integrator::Coning)],
        initial in any::<bool>(),
        stretches in proptest::collection::vec((behaviour(), 1usize..400, 1u64..3_000_000_000u64), 1..8),
        noise in proptest::collection::vec(-1.0..1.0f64, 64),
    ) {
        let mut c = config(kind, estimate_bias);
        c.propagator.integrator = integrator;
        if world {
            c.propagator.frame = GyroFrame::World;
        }
        if instant {
            c.rate_sample = RateSample::Instant;
        }
        if initial {
            c.initial_attitude = Some(orient_core::quat::quat(0.3, -0.1, 0.7, 0.64));
        }
        let mut e = Estimator::new(c);
        let mut t = 0u64;
        let mut k = 0usize;
        for (b, n, max_dt) in &stretches {
            for _ in 0..*n {
                k += 1;
                let r = |i: usize| &noise[(k * 7 + i) % 61..(k * 7 + i) % 61 + 3];
                t += 1 + (k as u64 * 2_654_435_761) % max_dt;
                let (gyro, acc, mag) = match b {
                    Behaviour::Still => (Vec3::zeros(), Some(Vec3::new(0.0, 0.0, 9.81)), Some(Vec3::new(0.0, 20.0, -40.0))),
                    Behaviour::Spin(w) => (Vec3::new(*w, -0.5 * w, 0.25 * w), Some(vec3(r(0), 50.0)), Some(vec3(r(1), 40.0))),
                    Behaviour::Random => (vec3(r(0), 10.0), Some(vec3(r(1), 30.0)), Some(vec3(r(2), 60.0))),
                    Behaviour::ZeroAcc => (vec3(r(0), 1.0), Some(Vec3::zeros()), Some(vec3(r(1), 40.0))),
                    Behaviour::ZeroMag => (vec3(r(0), 1.0), Some(vec3(r(1), 9.81)), Some(Vec3::zeros())),
                    Behaviour::ConstantMag => (vec3(r(0), 3.0), Some(vec3(r(1), 9.81)), Some(Vec3::new(1.0, 2.0, 3.0))),
                    Behaviour::Saturated => (Vec3::repeat(34.9), Some(Vec3::repeat(156.9)), Some(Vec3::repeat(4912.0))),
                    Behaviour::NoAccNoMag => (vec3(r(0), 2.0), None, None),
                };
                e.step(&ImuSample { t_ns: t, gyro, acc, mag }).unwrap();
                check(&e)?;
            }
        }
        // And the state round-trips.
        let r = Estimator::restore(*e.config(), &e.state());
        prop_assert_eq!(r.state(), e.state());
    }
}
