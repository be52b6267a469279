//! Accuracy on the BROAD recordings in `../shared/data/broad/` (BROAD's metric,
//! see `orient_testkit::broad`): each trial's figures are bounded just above
//! what was measured (BENCHMARKS.md §Estimation; VQF's same-run reference is
//! in `bench/estimation/`, not here), and the covariance is honest (mean NEES
//! over the movement phases in [1, 9]). Skips without the data, fails under
//! `CI=true` without it.

use super::config;
use orient_core::integrate::PropagatorConfig;
use orient_core::quat::Quat;
use orient_core::rotation::angle_between;
use orient_core::{EstimatorKind, GyroFrame, Integrator, Propagator, RateSample};
use orient_testkit::broad::{self, Align, Errors, Trial};

fn trials() -> Vec<Trial> {
    let Some(dir) = broad::data_dir() else {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI=true but the BROAD data (../shared/data/broad) is missing"
        );
        eprintln!("skipping: ../shared/data/broad is absent (see shared/data/README.md)");
        return Vec::new();
    };
    let paths = broad::trial_paths(&dir);
    assert!(!paths.is_empty(), "no CSV in {}", dir.display());
    paths.iter().map(|p| broad::load(p).unwrap()).collect()
}

/// Per trial (name prefix): bounds on marg total, imu inclination (degrees).
/// Measured values + about 3 %.
const BOUNDS: [(&str, f64, f64); 7] = [
    ("02_", 1.24, 0.43),
    ("07_", 1.62, 1.05),
    ("11_", 0.89, 0.42),
    ("21_", 3.13, 1.76),
    ("26_", 1.84, 0.58),
    ("28_", 2.79, 1.23),
    ("33_", 1.05, 0.61),
];

fn bound(name: &str) -> (f64, f64) {
    BOUNDS
        .iter()
        .find(|(p, _, _)| name.starts_with(p))
        .map_or((2.0, 1.0), |&(_, m, i)| (m, i))
}

fn figures(t: &Trial, kind: EstimatorKind) -> Errors {
    let (qs, covs) = broad::run(t, config(kind, true));
    let align = if kind == EstimatorKind::Marg {
        Align::None
    } else {
        Align::HeadingAtStart
    };
    broad::errors(t, &qs, &covs, align)
}

#[test]
fn broad_marg_and_imu_accuracy_and_nees() {
    let trials = trials();
    let (mut sum_marg, mut sum_imu) = (0.0, 0.0);
    for t in &trials {
        let m = figures(t, EstimatorKind::Marg);
        let i = figures(t, EstimatorKind::Imu);
        eprintln!("{}: marg {m:?}\n    imu {i:?}", t.name);
        let (bm, bi) = bound(&t.name);
        assert!(
            m.total_deg < bm,
            "{}: marg total {} >= {bm}",
            t.name,
            m.total_deg
        );
        assert!(
            i.inclination_deg < bi,
            "{}: imu inclination {} >= {bi}",
            t.name,
            i.inclination_deg
        );
        assert!(
            (1.0..=9.0).contains(&m.nees),
            "{}: marg NEES {}",
            t.name,
            m.nees
        );
        assert!(
            (1.0..=9.0).contains(&i.nees),
            "{}: imu NEES {}",
            t.name,
            i.nees
        );
        sum_marg += m.total_deg;
        sum_imu += i.inclination_deg;
    }
    if trials.len() == 7 {
        let (mm, mi) = (sum_marg / 7.0, sum_imu / 7.0);
        eprintln!("means: marg total {mm:.3}, imu inclination {mi:.3}");
        assert!(mm < 1.79, "marg mean total {mm}");
        assert!(mi < 0.86, "imu mean inclination {mi}");
    }
}

/// The attitude errors (deg) after 10 s windows, each integrated from the
/// truth at its start with the rates `rates` (rad/s, per sample).
fn window_errors(t: &Trial, rates: &[orient_core::Vec3]) -> Vec<f64> {
    let cfg = PropagatorConfig {
        integrator: Integrator::Coning,
        frame: GyroFrame::Body,
        max_gap_ns: 1_000_000_000,
    };
    let n = t.samples.len();
    let win = 10_000_000_000u64;
    let mut errs = Vec::new();
    let mut start = 0;
    while start < n {
        let t0 = t.samples[start].t_ns;
        let Some(q0) = t.truth[start] else {
            start += 1;
            continue;
        };
        let mut p = Propagator::new(q0, cfg);
        let mut end = start;
        while end < n && t.samples[end].t_ns - t0 <= win {
            p.step_sampled(t.samples[end].t_ns, rates[end], RateSample::Mean)
                .unwrap();
            end += 1;
        }
        if end >= n {
            break;
        }
        if let Some(q1) = t.truth[end - 1] {
            let q: Quat = p.attitude();
            errs.push(angle_between(&q, &q1).to_degrees());
        }
        start = end;
    }
    errs
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

#[test]
fn broad_gyro_bias_estimation_halves_the_window_error() {
    // Pooled over all trials' windows (the figure is one median).
    let (mut all_with, mut all_without) = (Vec::new(), Vec::new());
    for t in &trials() {
        let mut e = orient_core::Estimator::new(config(EstimatorKind::Gyro, true));
        let corrected: Vec<_> = t
            .samples
            .iter()
            .map(|s| {
                e.step(s).unwrap();
                e.body_rate()
            })
            .collect();
        let raw: Vec<_> = t.samples.iter().map(|s| s.gyro).collect();
        let (with, without) = (window_errors(t, &corrected), window_errors(t, &raw));
        eprintln!(
            "{}: 10 s windows, median error {:.3} deg with bias estimation, {:.3} without",
            t.name,
            median(with.clone()),
            median(without.clone())
        );
        all_with.extend(with);
        all_without.extend(without);
    }
    if all_with.is_empty() {
        return;
    }
    let (with, without) = (median(all_with), median(all_without));
    eprintln!("all trials: median {with:.3} deg with bias estimation, {without:.3} without");
    assert!(with <= 0.5 * without, "{with} vs {without}");
    assert!(with < 1.0, "median window error {with} deg");
}
