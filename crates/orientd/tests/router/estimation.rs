//! v1.1 over HTTP: the estimation fields of `PUT`, samples with `acc`/`mag`
//! (JSON and protobuf, with their rejections), the attitude document's new
//! members, and `GET /v1/streams/{id}/history`.

use crate::common::*;
use prost::Message;
use serde_json::{Value, json};

fn imu_json(n: u64, t0: u64) -> Value {
    let samples: Vec<Value> = (0..n)
        .map(|k| {
            let x = k as f64;
            let mut s = json!({"t_ns": t0 + k * 10_000_000,
                               "gyro": [0.01 * x.sin(), 0.02, -0.01],
                               "acc": [0.1, 0.2 * x.cos(), 9.8]});
            if k % 2 == 0 {
                s["mag"] = json!([20.0, 1.0, -40.0]);
            }
            s
        })
        .collect();
    json!({ "samples": samples })
}

async fn post_json(d: &Daemon, id: &str, body: &Value) -> Reply {
    d.json("POST", &format!("/v1/streams/{id}/samples"), body)
        .await
}

#[tokio::test]
async fn put_takes_and_echoes_the_estimation_fields() {
    let d = Daemon::new();
    let c = d
        .put(
            "m",
            &json!({"estimator": "marg", "gyro_bias": [0.01, -0.02, 0.0]}),
        )
        .await;
    let cfg = &c["config"];
    assert_eq!(cfg["estimator"], "marg");
    assert_eq!(cfg["gyro_bias"], json!([0.01, -0.02, 0.0]));
    assert_eq!(
        cfg["estimate_bias"], true,
        "marg estimates the bias by default"
    );
    assert_eq!(cfg["rate_sample"], "mean");
    assert_eq!(
        cfg["initial_attitude"],
        Value::Null,
        "from the first samples"
    );
    // The echoed config is a valid PUT body giving the same config.
    let again = d.put("m", cfg).await;
    assert_eq!(&again["config"], cfg);
    let c = d
        .put(
            "i",
            &json!({"estimator": "imu", "estimate_bias": false, "rate_sample": "instant"}),
        )
        .await;
    assert_eq!(
        (&c["config"]["estimate_bias"], &c["config"]["rate_sample"]),
        (&json!(false), &json!("instant"))
    );
    for (body, status) in [
        (json!({"estimator": "kalman"}), 400),
        (json!({"rate_sample": "average"}), 400),
        (json!({"estimate_bias": 1}), 400),
        (json!({"gyro_bias": [0.0, 0.0]}), 400),
        (json!({"gyro_bias": [0.0, 0.0, 11.0]}), 422),
    ] {
        let r = d.json("PUT", "/v1/streams/bad", &body).await;
        let p = r.problem(status);
        assert!(
            p["detail"].as_str().is_some_and(|s| !s.is_empty()),
            "{body}: {p}"
        );
    }
    assert_eq!(d.get("/v1/streams/bad").await.status.as_u16(), 404);
}

#[tokio::test]
async fn samples_carry_acc_and_mag_and_bad_ones_change_nothing() {
    let d = Daemon::new();
    for (id, estimator) in [("g", "gyro"), ("m", "marg")] {
        d.put(id, &json!({ "estimator": estimator })).await;
        let ok = post_json(&d, id, &imu_json(20, T0)).await.ok(200);
        assert_eq!(ok["accepted"], 20);
        let before = d.observe(id).await;
        let t = T0 + 1_000_000_000;
        for (sample, status) in [
            (json!({"t_ns": t, "gyro": [0, 0, 0], "acc": [0, 0]}), 400),
            (
                json!({"t_ns": t, "gyro": [0, 0, 0], "mag": [0, 0, 0, 0]}),
                400,
            ),
            (json!({"t_ns": t, "gyro": [0, 0, 0], "acc": "up"}), 400),
            (
                json!({"t_ns": t, "gyro": [0, 0, 0], "magnet": [0, 0, 0]}),
                400,
            ),
        ] {
            let body = json!({"samples": [{"t_ns": t - 1, "gyro": [0, 0, 0]}, sample]});
            post_json(&d, id, &body).await.problem(status);
            assert_eq!(d.observe(id).await, before, "{id}: {sample}");
        }
        // A non-finite number in JSON is a literal out of f64's range: 422.
        let body =
            format!(r#"{{"samples": [{{"t_ns": {t}, "gyro": [0, 0, 0], "acc": [0, 1e999, 0]}}]}}"#);
        d.call(
            "POST",
            &format!("/v1/streams/{id}/samples"),
            Some(JSON),
            body,
        )
        .await
        .problem(422);
        assert_eq!(d.observe(id).await, before);
        // Protobuf can carry NaN: 422 naming the member, and nothing changes.
        for (acc, mag, field) in [
            (vec![0.0, f64::NAN, 9.8], vec![], "acc"),
            (vec![], vec![f64::INFINITY, 0.0, 0.0], "mag"),
        ] {
            let b = orient_wire::pb::SampleBatch {
                t_ns: vec![t, t + 1],
                gyro: vec![0.0; 6],
                acc_index: if acc.is_empty() { vec![] } else { vec![1] },
                acc,
                mag_index: if mag.is_empty() { vec![] } else { vec![1] },
                mag,
            };
            let r = d
                .call(
                    "POST",
                    &format!("/v1/streams/{id}/samples"),
                    Some(PB),
                    b.encode_to_vec(),
                )
                .await;
            let p = r.problem(422);
            assert_eq!(p["index"], 1, "{p}");
            assert!(p["detail"].as_str().unwrap().contains(field), "{p}");
            assert_eq!(d.observe(id).await, before);
        }
        // Protobuf columns of the wrong shape: 400.
        let b = orient_wire::pb::SampleBatch {
            t_ns: vec![t],
            gyro: vec![0.0; 3],
            acc: vec![0.0; 4],
            ..Default::default()
        };
        d.call(
            "POST",
            &format!("/v1/streams/{id}/samples"),
            Some(PB),
            b.encode_to_vec(),
        )
        .await
        .problem(400);
        // A whole acc/mag batch over protobuf is accepted.
        let b = orient_wire::pb::SampleBatch {
            t_ns: vec![t, t + 10],
            gyro: vec![0.0; 6],
            acc: vec![0.0, 0.0, 9.8, 0.0, 0.0, 9.8],
            mag: vec![20.0, 0.0, -40.0],
            mag_index: vec![1],
            ..Default::default()
        };
        let r = d
            .call(
                "POST",
                &format!("/v1/streams/{id}/samples"),
                Some(PB),
                b.encode_to_vec(),
            )
            .await;
        assert_eq!(r.ok(200)["accepted"], 2);
    }
}

#[tokio::test]
async fn the_attitude_document_has_the_estimate_members_now_and_null_in_the_past() {
    let d = Daemon::new();
    d.put("g", &json!({"gyro_bias": [0.25, 0.0, -0.5]})).await;
    d.post_ok("g", &[(T0, [1.0, 0.0, 0.0]), (T0 + MS, [1.0, 0.0, 0.0])])
        .await;
    let a = d.attitude("g").await;
    assert_eq!(
        a["gyro_bias"],
        json!([0.25, 0.0, -0.5]),
        "the configured value"
    );
    assert_eq!(a["gyro_bias_sigma"], Value::Null, "not estimated");
    assert_eq!(a["rest"], false);
    assert_eq!(a["mag_disturbed"], false);
    assert!(
        a.as_object()
            .unwrap()
            .contains_key("orientation_covariance")
    );
    // The rate is bias-corrected, in the attitude, the forces and the past.
    assert_eq!(a["angular_velocity"], json!([0.75, 0.0, 0.5]));
    let f = d.get("/v1/streams/g/forces").await.ok(200);
    assert_eq!(f["angular_velocity"], json!([0.75, 0.0, 0.5]));
    let past = d
        .get(&format!("/v1/streams/g/attitude?t_ns={T0}"))
        .await
        .ok(200);
    assert_eq!(past["angular_velocity"], json!([0.75, 0.0, 0.5]));
    for k in [
        "gyro_bias",
        "gyro_bias_sigma",
        "rest",
        "mag_disturbed",
        "orientation_covariance",
    ] {
        assert_eq!(past[k], Value::Null, "{k} at a past time");
    }
}

#[tokio::test]
async fn history_lists_what_t_ns_answers_and_checks_its_parameters() {
    let d = Daemon::new();
    d.put("h", &json!({"estimator": "imu", "history_s": 3600.0}))
        .await;
    post_json(&d, "h", &imu_json(50, T0)).await.ok(200);
    let all = d.get("/v1/streams/h/history").await.ok(200);
    assert_eq!(all["next_t_ns"], Value::Null);
    let entries = all["samples"].as_array().unwrap();
    assert_eq!(entries.len(), 50);
    for e in entries {
        assert_eq!(e.as_object().unwrap().len(), 3, "{e}");
        let t = e["t_ns"].as_u64().unwrap();
        let a = d
            .get(&format!("/v1/streams/h/attitude?t_ns={t}"))
            .await
            .ok(200);
        assert_eq!(e["quaternion"], a["quaternion"], "at {t}");
        assert_eq!(e["angular_velocity"], a["angular_velocity"], "at {t}");
    }
    // Inclusive bounds.
    let t = |k: usize| entries[k]["t_ns"].as_u64().unwrap();
    let part = d
        .get(&format!(
            "/v1/streams/h/history?from_t_ns={}&to_t_ns={}",
            t(3),
            t(7)
        ))
        .await
        .ok(200);
    assert_eq!(part["samples"].as_array().unwrap(), &entries[3..=7]);
    let tail = d
        .get(&format!("/v1/streams/h/history?from_t_ns={}", t(48) + 1))
        .await
        .ok(200);
    assert_eq!(tail["samples"].as_array().unwrap(), &entries[49..]);
    let none = d.get("/v1/streams/h/history?to_t_ns=5").await.ok(200);
    assert_eq!(none, json!({"samples": [], "next_t_ns": null}));
    for (q, status) in [
        ("from_t_ns=x", 400),
        ("from_t_ns=-1", 400),
        ("to_t_ns=1.5", 400),
        ("since=3", 400),
        ("from_t_ns=10&to_t_ns=9", 422),
    ] {
        let r = d.get(&format!("/v1/streams/h/history?{q}")).await;
        r.problem(status);
    }
    d.get("/v1/streams/nope/history").await.problem(404);
}

/// More than one answer's worth (100,000 entries): the pages join up with
/// nothing repeated or skipped.
#[tokio::test]
async fn history_pages_over_more_than_100k_entries() {
    let d = Daemon::new();
    d.put("p", &json!({"history_s": 3600.0, "max_gap_s": 10.0}))
        .await;
    let n = 100_000 + 2_345;
    let mut sent = Vec::with_capacity(n);
    for chunk in (0..n as u64).collect::<Vec<_>>().chunks(50_000) {
        let batch: Vec<(u64, [f64; 3])> = chunk
            .iter()
            .map(|&k| (T0 + k * MS, [0.1, -0.2, 0.05 * (k % 7) as f64]))
            .collect();
        sent.extend(batch.iter().map(|s| s.0));
        d.post_ok("p", &batch).await;
    }
    let mut got = Vec::new();
    let mut path = "/v1/streams/p/history".to_string();
    let mut pages = 0;
    loop {
        let page = d.get(&path).await.ok(200);
        let entries = page["samples"].as_array().unwrap();
        assert!(entries.len() <= 100_000);
        got.extend(entries.iter().map(|e| e["t_ns"].as_u64().unwrap()));
        pages += 1;
        match page["next_t_ns"].as_u64() {
            Some(next) => path = format!("/v1/streams/p/history?from_t_ns={next}"),
            None => break,
        }
    }
    assert_eq!(pages, 2);
    assert_eq!(got, sent);
}
