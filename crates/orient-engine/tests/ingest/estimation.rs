//! v1.1 plumbing: the estimator's configuration and the samples' `acc`/`mag`
//! arrive, are validated, and give exactly what an in-process
//! [`orient_core::Estimator`] gives; the history listing pages through
//! everything with nothing repeated or skipped. (Estimation accuracy is the
//! core's to test.)

use super::{engine, id, state};
use orient_core::{Estimator, ImuSample, Vec3};
use orient_engine::{
    EstimatorKind, HISTORY_PAGE_LIMIT, HistoryError, IngestError, RateSample, RawStreamConfig,
    RejectReason, Sample,
};

/// A wobbling, tilted body at 100 Hz with jittered times: acc on every
/// sample, mag on every third.
fn imu_samples(n: usize, t0: u64) -> Vec<Sample> {
    (0..n)
        .map(|k| {
            let x = k as f64;
            let t = t0 + k as u64 * 10_000_000 + (k as u64 * 7919) % 1_000_000;
            Sample {
                t_ns: t,
                gyro: [0.3 * (0.05 * x).sin(), -0.2 * (0.03 * x).cos(), 0.1],
                acc: Some([0.5 * (0.02 * x).sin(), 0.3, 9.7]),
                mag: (k % 3 == 0).then_some([20.0, 5.0 * (0.01 * x).cos(), -40.0]),
            }
        })
        .collect()
}

fn marg_config() -> RawStreamConfig {
    RawStreamConfig {
        estimator: Some(EstimatorKind::Marg),
        gyro_bias: Some([0.01, -0.02, 0.005]),
        history_s: Some(3600.0),
        ..Default::default()
    }
}

fn core_sample(s: &Sample) -> ImuSample {
    ImuSample {
        t_ns: s.t_ns,
        gyro: Vec3::from(s.gyro),
        acc: s.acc.map(Vec3::from),
        mag: s.mag.map(Vec3::from),
    }
}

#[test]
fn config_fields_arrive_with_their_kind_defaults() {
    let e = engine();
    let (v, _) = e.put(&id("m"), &marg_config()).unwrap();
    let c = v.config;
    assert_eq!(c.estimator, EstimatorKind::Marg);
    assert_eq!(c.gyro_bias, Vec3::new(0.01, -0.02, 0.005));
    assert!(c.estimate_bias, "imu/marg estimate the bias by default");
    assert_eq!(c.rate_sample, RateSample::Mean);
    assert_eq!(c.initial_attitude, None, "from the sensors");
    let (g, _) = e.put(&id("g"), &RawStreamConfig::default()).unwrap();
    assert_eq!(g.config.estimator, EstimatorKind::Gyro);
    assert!(!g.config.estimate_bias);
    assert_eq!(g.config.rate_sample, RateSample::Instant);
    let bad = e.put(
        &id("b"),
        &RawStreamConfig {
            gyro_bias: Some([0.0, 20.0, 0.0]),
            ..Default::default()
        },
    );
    assert!(bad.is_err());
    assert!(e.view("b").is_err(), "an invalid config creates nothing");
}

#[test]
fn a_marg_stream_is_exactly_an_in_process_estimator() {
    for kind in [EstimatorKind::Gyro, EstimatorKind::Imu, EstimatorKind::Marg] {
        let e = engine();
        let raw = RawStreamConfig {
            estimator: Some(kind),
            ..marg_config()
        };
        let (v, _) = e.put(&id("m"), &raw).unwrap();
        let samples = imu_samples(1_000, 5);
        let mut est = Estimator::new(v.config.estimator_config());
        for chunk in samples.chunks(137) {
            e.ingest("m", chunk).unwrap();
        }
        let mut history = Vec::new();
        for s in &samples {
            // A gyro stream ignores acc and mag.
            let mut cs = core_sample(s);
            if kind == EstimatorKind::Gyro {
                (cs.acc, cs.mag) = (None, None);
            }
            est.step(&cs).unwrap();
            history.push((s.t_ns, est.attitude(), est.body_rate()));
        }
        let a = e.attitude("m").unwrap();
        assert_eq!(a.attitude, est.attitude(), "{kind:?}");
        assert_eq!(a.body_rate, est.body_rate());
        assert_eq!(a.body_angular_acceleration, est.body_angular_acceleration());
        assert_eq!(a.estimate, Some(est.view()));
        assert_eq!(e.snapshot("m").unwrap().estimator, est.state());
        let page = e.history("m", 0, u64::MAX, HISTORY_PAGE_LIMIT).unwrap();
        assert_eq!(page.next_t_ns, None);
        let got: Vec<_> = page
            .entries
            .iter()
            .map(|h| (h.t_ns, h.q, h.body_rate))
            .collect();
        assert_eq!(got, history, "{kind:?}: history is what was reported live");
        // A past time has no estimate fields.
        let past = e.attitude_at("m", samples[10].t_ns).unwrap();
        assert_eq!(past.estimate, None);
        assert_eq!(
            (past.attitude, past.body_rate),
            (history[10].1, history[10].2)
        );
    }
}

#[test]
fn a_gyro_stream_ignores_acc_and_mag() {
    let e = engine();
    e.put(&id("with"), &RawStreamConfig::default()).unwrap();
    e.put(&id("without"), &RawStreamConfig::default()).unwrap();
    let with = imu_samples(300, 0);
    let without: Vec<Sample> = with.iter().map(|s| Sample::gyro(s.t_ns, s.gyro)).collect();
    e.ingest("with", &with).unwrap();
    e.ingest("without", &without).unwrap();
    let (mut a, b) = (state(&e, "with"), state(&e, "without"));
    a.id.clone_from(&b.id);
    a.shm_key = b.shm_key;
    a.epoch = b.epoch;
    assert_eq!(a, b);
}

#[test]
fn non_finite_acc_or_mag_rejects_the_batch_naming_the_field() {
    for kind in [EstimatorKind::Gyro, EstimatorKind::Imu, EstimatorKind::Marg] {
        let e = engine();
        let raw = RawStreamConfig {
            estimator: Some(kind),
            ..Default::default()
        };
        e.put(&id("s"), &raw).unwrap();
        e.ingest("s", &imu_samples(10, 0)).unwrap();
        let before = state(&e, "s");
        let good = imu_samples(5, 1_000_000_000);
        for (field, bad) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
            .into_iter()
            .flat_map(|x| {
                let mut a = good.clone();
                a[2].acc = Some([0.0, x, 9.8]);
                let mut m = good.clone();
                m[2].mag = Some([x, 0.0, 0.0]);
                [("acc", a), ("mag", m)]
            })
        {
            let err = e.ingest("s", &bad).unwrap_err();
            assert!(
                matches!(err, IngestError::NonFinite { index: 2, field: f, .. } if f == field),
                "{kind:?} {field}: {err:?}"
            );
            assert!(
                err.to_string()
                    .starts_with(&format!("samples[2]: {field} ")),
                "{err}"
            );
            assert_eq!(err.reason(), Some(RejectReason::NonFinite));
            assert_eq!(state(&e, "s"), before, "{kind:?}: nothing changes");
        }
        let n = e.view("s").unwrap().counters.rejected[1];
        assert_eq!(n, 6 * 5, "every sample of each rejected batch is counted");
    }
}

#[test]
fn history_pages_have_no_repeat_and_no_gap() {
    let e = engine();
    e.put(
        &id("h"),
        &RawStreamConfig {
            history_s: Some(3600.0),
            max_gap_s: Some(10.0),
            ..Default::default()
        },
    )
    .unwrap();
    // 250,001 samples at 1 kHz (three batches: the engine takes 100,000 at most).
    let all: Vec<Sample> = (0..250_001u64)
        .map(|k| {
            Sample::gyro(
                1_000 + k * 1_000_000,
                [0.1, 0.2 * (k as f64 * 1e-3).sin(), 0.0],
            )
        })
        .collect();
    for chunk in all.chunks(100_000) {
        e.ingest("h", chunk).unwrap();
    }
    let mut from = 0;
    let mut seen = Vec::new();
    let mut pages = 0;
    loop {
        let p = e.history("h", from, u64::MAX, HISTORY_PAGE_LIMIT).unwrap();
        assert!(p.entries.len() <= HISTORY_PAGE_LIMIT);
        pages += 1;
        seen.extend(p.entries);
        match p.next_t_ns {
            Some(t) => from = t,
            None => break,
        }
    }
    assert_eq!(pages, 3);
    let times: Vec<u64> = seen.iter().map(|h| h.t_ns).collect();
    let expected: Vec<u64> = all.iter().map(|s| s.t_ns).collect();
    assert_eq!(times, expected, "every entry once, in order");
    for h in seen.iter().step_by(9_973) {
        let a = e.attitude_at("h", h.t_ns).unwrap();
        assert_eq!(
            (a.attitude, a.body_rate),
            (h.q, h.body_rate),
            "as ?t_ns= answers"
        );
    }
    // Inclusive bounds, between-sample bounds, a small limit, empty ranges.
    let t = |k: usize| all[k].t_ns;
    let p = e.history("h", t(10), t(20), 100).unwrap();
    assert_eq!(p.entries.len(), 11);
    assert_eq!((p.entries[0].t_ns, p.entries[10].t_ns), (t(10), t(20)));
    let p = e.history("h", t(10) + 1, t(20) - 1, 4).unwrap();
    assert_eq!(
        p.entries.iter().map(|h| h.t_ns).collect::<Vec<_>>(),
        [t(11), t(12), t(13), t(14)]
    );
    assert_eq!(p.next_t_ns, Some(t(15)));
    let p = e.history("h", t(15), t(20) - 1, 4).unwrap();
    assert_eq!(p.next_t_ns, Some(t(19)));
    let p = e.history("h", t(19), t(20) - 1, 4).unwrap();
    assert_eq!(p.entries.len(), 1);
    assert_eq!(p.next_t_ns, None, "t(19) was the last in range");
    assert!(e.history("h", 0, 999, 10).unwrap().entries.is_empty());
    assert!(
        e.history("h", t(250_000) + 1, u64::MAX, 10)
            .unwrap()
            .entries
            .is_empty()
    );
    assert_eq!(
        e.history("h", 5, 4, 10),
        Err(HistoryError::InvertedRange {
            from_t_ns: 5,
            to_t_ns: 4
        })
    );
    assert!(matches!(
        e.history("nope", 0, 1, 1),
        Err(HistoryError::NotFound(_))
    ));
}
