//! Theorem 5.5 and eqs. 5.9–5.16: kinematics.

use super::*;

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
