//! Noise-robust integrator step timing for a shared machine: the baseline and
//! each integrator run interleaved, 10,000 steps per round, many rounds, and
//! the *minimum* time per step of each is reported (what the code costs when
//! nothing else interferes), with the ratio to the baseline of the same run.
//! Criterion's `benches/integrators.rs` gives the full distributions.
//! Run: `cargo run --release -p orient-core --example steps`.

use nalgebra::UnitQuaternion;
use orient_core::integrate::PropagatorConfig;
use orient_core::quat::{Vec3, identity};
use orient_core::{GyroFrame, Integrator, Propagator};
use std::hint::black_box;
use std::time::Instant;

const N: usize = 10_000;

fn main() {
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    let samples: Vec<(u64, Vec3)> = (0..N as u64)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let (sb, cb) = f64::sin_cos(beta);
            let (st, ct) = (om * t).sin_cos();
            (k * 1_000_000, Vec3::new(-sb * st, sb * ct, cb - 1.0) * om)
        })
        .collect();
    let names = [
        "baseline (nalgebra from_scaled_axis)",
        "euler",
        "exp",
        "coning",
    ];
    let mut best = [f64::INFINITY; 4];
    for _round in 0..200 {
        for (i, b) in best.iter_mut().enumerate() {
            let start = Instant::now();
            if i == 0 {
                let mut q = UnitQuaternion::<f64>::identity();
                let mut prev = None;
                for &(t, w) in black_box(&samples) {
                    if let Some(p) = prev {
                        q *= UnitQuaternion::from_scaled_axis(w * ((t - p) as f64 * 1e-9));
                    }
                    prev = Some(t);
                }
                black_box(q);
            } else {
                let integrator = [Integrator::Euler, Integrator::Exp, Integrator::Coning][i - 1];
                let cfg = PropagatorConfig {
                    integrator,
                    frame: GyroFrame::Body,
                    max_gap_ns: u64::MAX,
                };
                let mut p = Propagator::new(identity(), cfg);
                for &(t, w) in black_box(&samples) {
                    let _ = black_box(p.step(t, w));
                }
                black_box(p.attitude());
            }
            *b = b.min(start.elapsed().as_secs_f64() / N as f64);
        }
    }
    println!("| step | ns (min of 200 rounds) | steps/s | ÷ baseline |");
    println!("|---|---|---|---|");
    for (n, b) in names.iter().zip(best) {
        println!(
            "| {n} | {:.1} | {:.1} M | {:.2} |",
            b * 1e9,
            1e-6 / b,
            b / best[0]
        );
    }
}
