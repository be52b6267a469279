//! Benchmark: samples per second of `Propagator::step` for each integrator (body-frame rates), next to a bare nalgebra baseline loop, over the same 10,000 coning-motion samples at 1 kHz.
//!
//! Run: `cargo bench -p orient-core --bench integrators`. Each iteration
//! integrates the whole precomputed buffer from a fresh propagator, so the
//! reported throughput (`Throughput::Elements`) is samples per second.
//!
//! The baseline is the least a propagator can do per sample: compute `dt` from
//! the nanosecond clock and apply `q = q * UnitQuaternion::from_scaled_axis(ω dt)` (written `q *=`)
//! with nalgebra's own types, without validation, gap handling, rate history or
//! renormalisation.
//!
//! `std::hint::black_box` is used rather than `criterion::black_box`: in
//! criterion 0.8 the latter is a deprecated alias of the former.

use orient_testkit as common;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::UnitQuaternion;
use orient_core::integrate::PropagatorConfig;
use orient_core::quat::{Vec3, identity};
use orient_core::{GyroFrame, Integrator, Propagator};
use std::hint::black_box;
use std::time::Duration;

/// Samples per iteration.
const N: usize = 10_000;
/// Sample interval, ns (1 kHz).
const DT_NS: u64 = 1_000_000;

/// `N` samples `(t_ns, body rate)` of the coning motion (Ω = 2π rad/s, β = 10°);
/// `Vec3` is nalgebra's `Vector3<f64>`, so the baseline uses the same buffer.
fn samples() -> Vec<(u64, Vec3)> {
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    (0..N as u64)
        .map(|k| {
            let t_ns = k * DT_NS;
            (t_ns, common::coning_body_rate(om, beta, t_ns as f64 * 1e-9))
        })
        .collect()
}

fn bench_integrators(c: &mut Criterion) {
    let samples = samples();
    let mut g = c.benchmark_group("propagate_10k_samples_1khz");
    g.throughput(Throughput::Elements(N as u64))
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));

    g.bench_function("baseline_nalgebra_from_scaled_axis", |b| {
        b.iter(|| {
            let mut q = UnitQuaternion::<f64>::identity();
            let mut prev = None;
            for &(t_ns, w) in black_box(&samples) {
                if let Some(p) = prev {
                    let dt = (t_ns - p) as f64 * 1e-9;
                    q *= UnitQuaternion::from_scaled_axis(w * dt); // q = q * exp(½ ω dt)
                }
                prev = Some(t_ns);
            }
            black_box(q)
        });
    });

    for (name, integrator) in [
        ("euler", Integrator::Euler),
        ("exp", Integrator::Exp),
        ("coning", Integrator::Coning),
    ] {
        let config = PropagatorConfig {
            integrator,
            frame: GyroFrame::Body,
            max_gap_ns: u64::MAX,
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut p = Propagator::new(identity(), config);
                for &(t_ns, w) in black_box(&samples) {
                    let _outcome = black_box(p.step(t_ns, w));
                }
                black_box(p.attitude())
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench_integrators);
criterion_main!(benches);
