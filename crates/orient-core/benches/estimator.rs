//! Benchmark: time per sample of `Estimator::step` for `marg`, `imu`, `gyro`
//! with bias estimation and plain `gyro` (the v1 propagation), over the same
//! 10,000 samples at 285.7 Hz (BROAD's rate): coning motion with gravity and
//! a magnetic field as the accelerometer and magnetometer would read them.
//!
//! Run: `cargo bench -p orient-core --bench estimator`. Each iteration steps
//! a fresh estimator through the whole buffer (`Throughput::Elements`: samples
//! per second). The baseline, VQF's C++ `updateBatch` per sample, is measured
//! right before or after by `bench/estimation/run.sh`, which prints it (BENCHMARKS.md
//! §Estimation).

use orient_testkit as common;

use common::broad::default_config;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use orient_core::quat::{Vec3, conj};
use orient_core::rotation::rotate;
use orient_core::{Estimator, EstimatorKind, ImuSample};
use std::hint::black_box;
use std::time::Duration;

const N: usize = 10_000;
const DT_NS: u64 = 3_500_000;

fn samples() -> Vec<ImuSample> {
    let (om, beta) = (2.0 * std::f64::consts::PI, 10f64.to_radians());
    (0..N as u64)
        .map(|k| {
            let t_ns = k * DT_NS;
            let t = t_ns as f64 * 1e-9;
            let c = conj(&common::coning_attitude(om, beta, t));
            ImuSample {
                t_ns,
                gyro: common::coning_body_rate(om, beta, t) + Vec3::new(0.003, 0.002, -0.004),
                acc: Some(rotate(&c, &Vec3::new(0.0, 0.0, 9.81))),
                mag: Some(rotate(&c, &Vec3::new(0.0, 15.0, -40.0))),
            }
        })
        .collect()
}

fn bench_estimator(c: &mut Criterion) {
    let samples = samples();
    let mut g = c.benchmark_group("estimator_step_10k_samples_285hz");
    g.throughput(Throughput::Elements(N as u64))
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    for (name, kind, bias) in [
        ("marg", EstimatorKind::Marg, true),
        ("imu", EstimatorKind::Imu, true),
        ("gyro_estimate_bias", EstimatorKind::Gyro, true),
        ("gyro", EstimatorKind::Gyro, false),
    ] {
        let cfg = default_config(kind, bias);
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut e = Estimator::new(cfg);
                for s in black_box(&samples) {
                    let _ = e.step(s);
                }
                black_box(e.attitude())
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench_estimator);
criterion_main!(benches);
