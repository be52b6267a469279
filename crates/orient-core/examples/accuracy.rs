//! Prints the coning-benchmark error table of BENCHMARKS.md:
//! attitude error after 60 s of `q(t) = Rz(Ωt)·Rx(β)·Rz(−Ωt)` (Ω = 2π rad/s,
//! β = 10°) for each integrator, at 100 Hz and 1 kHz, uniform and with ±20 %
//! clock jitter; then the same at 100 Hz with each sample the exact mean rate
//! over its interval (`rate_sample: mean`).
//! Run: `cargo run --release -p orient-core --example accuracy`.

use orient_core::integrate::{PropagatorConfig, integrate};
use orient_core::quat::{Quat, Vec3, mul, quat};
use orient_core::rotation::angle_between;
use orient_core::{GyroFrame, Integrator, Propagator, RateSample};

fn qz(a: f64) -> Quat {
    let (s, c) = (0.5 * a).sin_cos();
    quat(0.0, 0.0, s, c)
}

fn attitude(om: f64, beta: f64, t: f64) -> Quat {
    let (s, c) = (0.5 * beta).sin_cos();
    mul(&mul(&qz(om * t), &quat(s, 0.0, 0.0, c)), &qz(-om * t))
}

fn body_rate(om: f64, beta: f64, t: f64) -> Vec3 {
    let (sb, cb) = beta.sin_cos();
    let (st, ct) = (om * t).sin_cos();
    Vec3::new(-sb * st, sb * ct, cb - 1.0) * om
}

fn times(hz: f64, jitter: f64, seed: u64) -> Vec<u64> {
    let mut state = seed;
    let mut uniform = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (h, end) = (1e9 / hz, 60_000_000_000u64);
    let mut out = vec![0u64];
    let mut t = 0u64;
    while t < end {
        t = (t + ((h * (1.0 + jitter * uniform())).round() as u64).max(1)).min(end);
        out.push(t);
    }
    out
}

fn main() {
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    println!("| rate | clock | euler (rad) | exp (rad) | coning (rad) |");
    println!("|---|---|---|---|---|");
    for hz in [100.0, 1000.0] {
        for jitter in [0.0, 0.2] {
            let ts = times(hz, jitter, 1);
            let samples: Vec<(u64, Vec3)> = ts
                .iter()
                .map(|&t| (t, body_rate(om, beta, t as f64 * 1e-9)))
                .collect();
            let truth = attitude(om, beta, *ts.last().unwrap_or(&0) as f64 * 1e-9);
            let errs: Vec<String> = [Integrator::Euler, Integrator::Exp, Integrator::Coning]
                .iter()
                .map(|&integrator| {
                    let cfg = PropagatorConfig {
                        integrator,
                        frame: GyroFrame::Body,
                        max_gap_ns: u64::MAX,
                    };
                    let q = integrate(attitude(om, beta, 0.0), cfg, &samples);
                    format!("{:.2e}", angle_between(&q, &truth))
                })
                .collect();
            let clock = if jitter == 0.0 {
                "uniform"
            } else {
                "±20 % jitter"
            };
            println!("| {hz} Hz | {clock} | {} |", errs.join(" | "));
        }
    }
    println!();
    println!("Mean-rate samples (`rate_sample: mean`), 100 Hz:");
    println!();
    println!("| clock | exp (rad) | coning (rad) |");
    println!("|---|---|---|");
    for jitter in [0.0, 0.2] {
        let ts = times(100.0, jitter, 1);
        let truth = attitude(om, beta, *ts.last().unwrap_or(&0) as f64 * 1e-9);
        let errs: Vec<String> = [Integrator::Exp, Integrator::Coning]
            .iter()
            .map(|&integrator| {
                let cfg = PropagatorConfig {
                    integrator,
                    frame: GyroFrame::Body,
                    max_gap_ns: u64::MAX,
                };
                let mut p = Propagator::new(attitude(om, beta, 0.0), cfg);
                for (k, &t) in ts.iter().enumerate() {
                    let t1 = t as f64 * 1e-9;
                    let t0 = if k == 0 {
                        t1 - 0.01
                    } else {
                        ts[k - 1] as f64 * 1e-9
                    };
                    let _ = p.step_sampled(t, mean_rate(om, beta, t0, t1), RateSample::Mean);
                }
                format!("{:.2e}", angle_between(&p.attitude(), &truth))
            })
            .collect();
        let clock = if jitter == 0.0 {
            "uniform"
        } else {
            "±20 % jitter"
        };
        println!("| {clock} | {} |", errs.join(" | "));
    }
}

/// The exact mean body rate over `(t0, t1]`: `∫ ω_b` in closed form over the interval.
fn mean_rate(om: f64, beta: f64, t0: f64, t1: f64) -> Vec3 {
    let (sb, cb) = beta.sin_cos();
    Vec3::new(
        sb * ((om * t1).cos() - (om * t0).cos()),
        sb * ((om * t1).sin() - (om * t0).sin()),
        om * (cb - 1.0) * (t1 - t0),
    ) / (t1 - t0)
}
