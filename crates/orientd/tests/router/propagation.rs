//! Propagation semantics: the first sample sets the clock, constant rates give the closed form, gaps are held and counted.

use crate::common::*;
use serde_json::{Value, json};

#[tokio::test]
async fn the_first_sample_only_sets_the_clock() {
    let d = Daemon::new();
    let q0 = qnorm([0.1, -0.3, 0.2, 0.9]);
    for integrator in ["euler", "exp", "coning"] {
        for frame in ["body", "world"] {
            let id = format!("{integrator}-{frame}");
            d.put(
                &id,
                &json!({"initial_attitude": q0, "integrator": integrator, "gyro_frame": frame}),
            )
            .await;
            let r = d.post_ok(&id, &[(T0, [1.0, -2.0, 3.0])]).await;
            close(&id, nums::<4>(&r["attitude"]), q0, 1e-15);
            let a = d.attitude(&id).await;
            close(&id, nums::<4>(&a["quaternion"]), q0, 1e-15);
            assert_eq!(a["samples"], 1);
            assert_eq!(a["t_ns"], T0);
            let want_w = if frame == "body" {
                [1.0, -2.0, 3.0]
            } else {
                rotate(qconj(q0), [1.0, -2.0, 3.0])
            };
            close(&id, nums::<3>(&a["angular_velocity"]), want_w, 1e-14);
        }
    }
}

#[tokio::test]
async fn constant_rate_gives_the_closed_form_attitude() {
    let d = Daemon::new();
    let q0 = qnorm([0.2, 0.1, -0.4, 0.8]);
    let w = [0.4, -0.7, 1.1];
    let dt_s = 0.01;
    let n = 201u64; // 200 intervals: 2 s
    let samples: Batch = (0..n).map(|k| (T0 + k * 10 * MS, w)).collect();
    let total = dt_s * (n - 1) as f64;
    let wn = norm3(w);
    let axis = scale3(1.0 / wn, w);
    // euler: normalise(q ⊗ (½ω dt, 1)) = q ⊗ rotation by 2·atan(|ω| dt / 2).
    let euler_step = 2.0 * (0.5 * wn * dt_s).atan();
    for frame in ["body", "world"] {
        let compose = |inc: [f64; 4]| {
            if frame == "body" {
                qmul(q0, inc)
            } else {
                qmul(inc, q0)
            }
        };
        let exact = compose(rotvec(scale3(total, w)));
        let euler = compose(axis_angle(axis, euler_step * (n - 1) as f64));
        // (integrator, expected, tolerance, sent in how many batches)
        let cases = [
            ("exp", exact, 1e-12, 1),
            ("coning", exact, 1e-11, 1),
            ("euler", euler, 1e-12, 1),
            ("coning", exact, 1e-11, 7),
            ("exp", exact, 1e-12, 3),
        ];
        let mut answers = Vec::new();
        for (i, (integrator, want, tol, parts)) in cases.iter().enumerate() {
            let id = format!("{frame}-{i}");
            let desc = d
                .put(
                    &id,
                    &json!({"initial_attitude": q0, "integrator": integrator, "gyro_frame": frame}),
                )
                .await;
            assert_eq!(desc["config"]["integrator"], *integrator);
            assert_eq!(desc["config"]["gyro_frame"], frame);
            let chunk = samples.len().div_ceil(*parts);
            let mut last = Value::Null;
            for part in samples.chunks(chunk) {
                last = d.post_ok(&id, part).await;
            }
            let a = d.attitude(&id).await;
            assert_eq!(a["samples"], n);
            assert_eq!(a["t_ns"], T0 + (n - 1) * 10 * MS);
            assert_eq!(a["quaternion"], last["attitude"]);
            let q = nums::<4>(&a["quaternion"]);
            close(&format!("{id} {integrator}"), q, *want, *tol);
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-14, "{id}: |q| = {norm}");
            let want_w = if frame == "body" {
                w
            } else {
                rotate(qconj(q), w)
            };
            close(&id, nums::<3>(&a["angular_velocity"]), want_w, 1e-12);
            answers.push(q);
        }
        // coning equals exp to 1e-12 for a constant rate.
        close(
            &format!("{frame}: coning vs exp"),
            answers[1],
            answers[0],
            1e-12,
        );
        // Body and world differ for this q0 (the frame really is used).
        let other = if frame == "body" {
            qmul(rotvec(scale3(total, w)), q0)
        } else {
            qmul(q0, rotvec(scale3(total, w)))
        };
        let diff = answers[0]
            .iter()
            .zip(&other)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff > 1e-2, "{frame}: body and world frames agree?");
    }
}

#[tokio::test]
async fn a_gap_longer_than_max_gap_s_is_held_and_counted() {
    let d = Daemon::new();
    let q0 = qnorm([0.0, 0.3, 0.0, 1.0]);
    let w = [0.2, 0.5, -0.3];
    for integrator in ["exp", "coning", "euler"] {
        let id = format!("gap-{integrator}");
        d.put(
            &id,
            &json!({"initial_attitude": q0, "integrator": integrator, "max_gap_s": 0.5}),
        )
        .await;
        // Intervals: 0.1, 0.1, 0.5 (= max_gap_s: integrated), 1.3 (a gap:
        // held), 0.1, 0.1 → 0.9 s integrated in 5 intervals.
        let times_ms = [0u64, 100, 200, 700, 2000, 2100, 2200];
        let samples: Batch = times_ms.iter().map(|&t| (T0 + t * MS, w)).collect();
        // In two requests, the gap between them.
        d.post_ok(&id, &samples[..4]).await;
        let held = d.attitude(&id).await;
        let r = d.post_ok(&id, &samples[4..5]).await;
        assert_eq!(
            r["attitude"], held["quaternion"],
            "{id}: held across the gap"
        );
        d.post_ok(&id, &samples[5..]).await;
        let a = d.attitude(&id).await;
        let desc = d.describe(&id).await;
        assert_eq!(desc["counters"]["gaps"], 1, "{desc}");
        assert_eq!(desc["counters"]["accepted"], 7, "{desc}");
        assert_eq!(a["samples"], 7);
        let want = if integrator == "euler" {
            let wn = norm3(w);
            let step = |dt: f64| 2.0 * (0.5 * wn * dt).atan();
            let angle = 4.0 * step(0.1) + step(0.5);
            qmul(q0, axis_angle(scale3(1.0 / wn, w), angle))
        } else {
            qmul(q0, rotvec(scale3(0.9, w)))
        };
        close(&id, nums::<4>(&a["quaternion"]), want, 1e-12);
    }
    // A gap inside one batch counts as well; two gaps count twice.
    d.put("g2", &json!({"max_gap_s": 0.01, "integrator": "exp"}))
        .await;
    d.post_ok(
        "g2",
        &[
            (T0, w),
            (T0 + 20 * MS, w),
            (T0 + 25 * MS, w),
            (T0 + 50 * MS, w),
        ],
    )
    .await;
    assert_eq!(d.describe("g2").await["counters"]["gaps"], 2);
    close(
        "g2",
        nums::<4>(&d.attitude("g2").await["quaternion"]),
        rotvec(scale3(0.005, w)),
        1e-13,
    );
}
