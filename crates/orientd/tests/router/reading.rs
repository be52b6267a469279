//! Reading: the attitude document's conventions and time queries.

use crate::common::*;
use serde_json::json;

#[tokio::test]
async fn attitude_document_follows_the_conventions() {
    let d = Daemon::new();
    // Before the first sample.
    d.put("s", &json!({})).await;
    let a = d.attitude("s").await;
    assert_eq!(
        a,
        json!({"t_ns": null, "quaternion": [0.0, 0.0, 0.0, 1.0],
               "matrix": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
               "euler": {"roll": 0.0, "pitch": 0.0, "yaw": 0.0},
               "angular_velocity": [0.0, 0.0, 0.0], "samples": 0,
               // v1.1: a gyro stream's bias is the configured one, not estimated.
               "gyro_bias": [0.0, 0.0, 0.0], "gyro_bias_sigma": null, "rest": false,
               "mag_disturbed": false, "orientation_covariance": null})
    );
    // 90° about z: the body x axis points along world y.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    d.put("z90", &json!({"initial_attitude": [0.0, 0.0, h, h]}))
        .await;
    let a = d.attitude("z90").await;
    close_m(
        "z90 matrix",
        mat(&a["matrix"]),
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        1e-15,
    );
    let e = &a["euler"];
    close(
        "z90 euler",
        [
            e["roll"].as_f64().unwrap(),
            e["pitch"].as_f64().unwrap(),
            e["yaw"].as_f64().unwrap(),
        ],
        [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        1e-15,
    );
    // (roll, pitch, yaw) → q = qz(yaw) ⊗ qy(pitch) ⊗ qx(roll), built here.
    let angles = [
        (0.3, -0.4, 1.1),
        (-2.5, 1.2, -3.0),
        (1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, 0.0, 1.0),
        (0.7, -1.5, 2.9),
        (3.1, 0.2, -0.1),
    ];
    for (i, (roll, pitch, yaw)) in angles.into_iter().enumerate() {
        let q = qmul(
            qmul(
                axis_angle([0.0, 0.0, 1.0], yaw),
                axis_angle([0.0, 1.0, 0.0], pitch),
            ),
            axis_angle([1.0, 0.0, 0.0], roll),
        );
        let id = format!("e{i}");
        d.put(&id, &json!({"initial_attitude": q})).await;
        let w = [0.3, -0.2, 0.6];
        d.post_ok(&id, &[(T0, w)]).await;
        let a = d.attitude(&id).await;
        assert_eq!(a["t_ns"], T0);
        assert_eq!(a["samples"], 1);
        let got_q = nums::<4>(&a["quaternion"]);
        close(&id, got_q, q, 1e-15);
        let m = mat(&a["matrix"]);
        let want_m = matrix_of(q);
        close_m(&format!("{id} matrix = R(q)"), m, want_m, 1e-15);
        let by_angles = matmul(matmul(rz(yaw), ry(pitch)), rx(roll));
        close_m(&format!("{id} R = Rz Ry Rx"), m, by_angles, 1e-14);
        // v_world = R · v_body.
        let v = [0.3, -1.7, 2.2];
        close(&id, matvec(m, v), rotate(q, v), 1e-14);
        let e = &a["euler"];
        let got = [
            e["roll"].as_f64().unwrap(),
            e["pitch"].as_f64().unwrap(),
            e["yaw"].as_f64().unwrap(),
        ];
        close(&format!("{id} euler"), got, [roll, pitch, yaw], 1e-12);
        assert!(got[1].abs() <= std::f64::consts::FRAC_PI_2);
        close_m(
            &format!("{id} Rz(yaw) Ry(pitch) Rx(roll) of the answer"),
            matmul(matmul(rz(got[2]), ry(got[1])), rx(got[0])),
            m,
            1e-12,
        );
        close(&id, nums::<3>(&a["angular_velocity"]), w, 0.0);
    }
    // Pitch stays in [−π/2, π/2] for a rotation beyond it: 2 rad about y.
    d.put(
        "beyond",
        &json!({"initial_attitude": axis_angle([0.0, 1.0, 0.0], 2.0)}),
    )
    .await;
    let a = d.attitude("beyond").await;
    let e = &a["euler"];
    let got = [
        e["roll"].as_f64().unwrap(),
        e["pitch"].as_f64().unwrap(),
        e["yaw"].as_f64().unwrap(),
    ];
    close(
        "beyond pitch",
        [got[1]],
        [std::f64::consts::PI - 2.0],
        1e-12,
    );
    close_m(
        "beyond",
        matmul(matmul(rz(got[2]), ry(got[1])), rx(got[0])),
        mat(&a["matrix"]),
        1e-12,
    );
    // Gimbal lock (pitch = ±π/2): roll and yaw are not separable, but the
    // angles still give R back.
    for (k, (roll, pitch, yaw)) in [
        (0.3, std::f64::consts::FRAC_PI_2, 0.2),
        (-1.0, -std::f64::consts::FRAC_PI_2, 2.0),
    ]
    .into_iter()
    .enumerate()
    {
        let q = qmul(
            qmul(
                axis_angle([0.0, 0.0, 1.0], yaw),
                axis_angle([0.0, 1.0, 0.0], pitch),
            ),
            axis_angle([1.0, 0.0, 0.0], roll),
        );
        let id = format!("lock{k}");
        d.put(&id, &json!({"initial_attitude": q})).await;
        let a = d.attitude(&id).await;
        let e = &a["euler"];
        let got = [
            e["roll"].as_f64().unwrap(),
            e["pitch"].as_f64().unwrap(),
            e["yaw"].as_f64().unwrap(),
        ];
        close(&id, [got[1]], [pitch], 1e-7);
        assert!(got[1].abs() <= std::f64::consts::FRAC_PI_2, "{id}: {got:?}");
        close_m(
            &id,
            matmul(matmul(rz(got[2]), ry(got[1])), rx(got[0])),
            mat(&a["matrix"]),
            1e-12,
        );
        close_m(&id, mat(&a["matrix"]), matrix_of(q), 1e-15);
    }
}

#[tokio::test]
async fn time_queries_are_exact_at_samples_and_slerp_between() {
    let d = Daemon::new();
    d.put("s", &json!({"history_s": 0.05})).await;
    // Rate ramp so that consecutive attitudes differ in axis.
    let mut answers = Vec::new();
    let times: Vec<u64> = (0..30).map(|k| T0 + k * 7 * MS).collect();
    for (k, &t) in times.iter().enumerate() {
        let kf = k as f64;
        let w = [0.5 + 0.1 * kf, -0.3 * kf.sin(), 0.8];
        let r = d.post_ok("s", &[(t, w)]).await;
        answers.push((t, nums::<4>(&r["attitude"]), w));
    }
    let newest = *times.last().unwrap();
    // Exact at each kept sample time (the newest 50 ms: 8 samples at least).
    for &(t, q, w) in answers.iter().rev().take(8) {
        let a = d
            .get(&format!("/v1/streams/s/attitude?t_ns={t}"))
            .await
            .ok(200);
        assert_eq!(a["t_ns"], t);
        close(&format!("at {t}"), nums::<4>(&a["quaternion"]), q, 0.0);
        close_m(
            &format!("matrix at {t}"),
            mat(&a["matrix"]),
            matrix_of(q),
            1e-15,
        );
        close(
            &format!("rate at {t}"),
            nums::<3>(&a["angular_velocity"]),
            w,
            1e-15,
        );
    }
    // Between two samples: slerp.
    for (i, f) in [(25usize, 0.5), (27, 0.25), (28, 0.9)] {
        let (t_lo, q_lo, _) = answers[i];
        let (t_hi, q_hi, _) = answers[i + 1];
        let t = t_lo + ((t_hi - t_lo) as f64 * f) as u64;
        let f = (t - t_lo) as f64 / (t_hi - t_lo) as f64;
        let a = d
            .get(&format!("/v1/streams/s/attitude?t_ns={t}"))
            .await
            .ok(200);
        assert_eq!(a["t_ns"], t);
        let q = nums::<4>(&a["quaternion"]);
        close(&format!("slerp at {t}"), q, slerp(q_lo, q_hi, f), 1e-14);
        close_m(
            &format!("matrix at {t}"),
            mat(&a["matrix"]),
            matrix_of(q),
            1e-14,
        );
    }
    // The oldest time that history_s promises is inside the kept range.
    let edge = newest - 50 * MS;
    d.get(&format!("/v1/streams/s/attitude?t_ns={edge}"))
        .await
        .ok(200);
    // Outside: 422 with the range.
    for t in [newest + 1, T0, 0, u64::MAX, edge - 8 * MS] {
        let r = d.get(&format!("/v1/streams/s/attitude?t_ns={t}")).await;
        let p = r.problem(422);
        let range = &p["range"];
        let (lo, hi) = (
            range["oldest_t_ns"].as_u64().expect("oldest_t_ns"),
            range["newest_t_ns"].as_u64().expect("newest_t_ns"),
        );
        assert_eq!(hi, newest, "{p}");
        assert!(lo <= edge && lo > T0, "{p}");
        assert!(t < lo || t > hi, "{p}");
    }
    // Malformed queries: 400.
    for q in [
        "t_ns=abc",
        "t_ns=-1",
        "t_ns=1.5",
        "t_ns=18446744073709551616",
        "t_ns=1&t_ns=2",
    ] {
        d.get(&format!("/v1/streams/s/attitude?{q}"))
            .await
            .problem(400);
    }
    // No sample yet: 422 for any time.
    d.put("empty", &json!({})).await;
    d.get("/v1/streams/empty/attitude?t_ns=5")
        .await
        .problem(422);
    d.get("/v1/streams/nope/attitude?t_ns=5").await.problem(404);
}
