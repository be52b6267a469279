//! JSON DTO behaviour beyond the contract's examples: unknown fields, enums, nulls,
//! the multi-stream answer, problem documents, and what serde_json does with
//! numbers JSON cannot hold.

use std::collections::BTreeMap;

use crate::common::{assert_json_eq, parse_err, round_trip};
use orient_wire::{
    NonFinite,
    json::{
        AttitudeDoc, AttitudeQuery, BatchOutcome, Body, BodyPatch, Counters, Euler, GyroFrame,
        IngestResponse, Integrator, MultiIngestResponse, Problem, SampleJson, SamplesRequest,
        StreamConfig, StreamConfigRequest, StreamDescription, StreamList,
    },
};
use serde_json::{Value, json};

#[test]
fn empty_put_body_means_all_defaults() {
    let req: StreamConfigRequest = round_trip("{}");
    assert_eq!(req, StreamConfigRequest::default());
}

#[test]
fn null_reads_as_absent() {
    let req: StreamConfigRequest = serde_json::from_str(r#"{"max_rate": null}"#).expect("parses");
    assert_eq!(req.max_rate, None);
}

#[test]
fn unknown_fields_are_rejected_in_every_request() {
    let err = parse_err::<StreamConfigRequest>(r#"{"max_rte": 5}"#);
    assert!(err.contains("unknown field `max_rte`"), "{err}");
    let err = parse_err::<StreamConfigRequest>(r#"{"body": {"mas": 2}}"#);
    assert!(err.contains("unknown field `mas`"), "{err}");
    parse_err::<BodyPatch>(r#"{"mass": 1, "velocity": [0,0,0]}"#);
    parse_err::<SamplesRequest>(r#"{"samples": [], "stream": "x"}"#);
    // (`acc` and `mag` are v1.1 members; a misspelt one is still refused.)
    parse_err::<SamplesRequest>(
        r#"{"samples": [{"t_ns": 1, "gyro": [0,0,0], "accel": [0,0,9.8]}]}"#,
    );
    parse_err::<orient_wire::json::MultiSamplesRequest>(
        r#"{"batches": [{"stream": "a", "samples": [], "extra": 1}]}"#,
    );
}

#[test]
fn enums_are_lowercase_and_closed() {
    for (text, frame) in [
        (r#""body""#, GyroFrame::Body),
        (r#""world""#, GyroFrame::World),
    ] {
        assert_eq!(
            serde_json::from_str::<GyroFrame>(text).expect("parses"),
            frame
        );
        assert_eq!(serde_json::to_string(&frame).expect("writes"), text);
    }
    for (text, integ) in [
        (r#""euler""#, Integrator::Euler),
        (r#""exp""#, Integrator::Exp),
        (r#""coning""#, Integrator::Coning),
    ] {
        assert_eq!(
            serde_json::from_str::<Integrator>(text).expect("parses"),
            integ
        );
        assert_eq!(serde_json::to_string(&integ).expect("writes"), text);
    }
    parse_err::<GyroFrame>(r#""Body""#);
    parse_err::<Integrator>(r#""rk4""#);
}

#[test]
fn patch_body_accepts_any_subset() {
    let all = ["mass", "point", "point_velocity"];
    let values = [json!(2.5), json!([1, 0, 0]), json!([0, 0.5, 0])];
    for mask in 0..8u8 {
        let mut obj = serde_json::Map::new();
        for i in 0..3 {
            if mask & (1 << i) != 0 {
                obj.insert(all[i].into(), values[i].clone());
            }
        }
        let text = Value::Object(obj).to_string();
        let patch: BodyPatch = round_trip(&text);
        assert_eq!(patch.mass.is_some(), mask & 1 != 0);
        assert_eq!(patch.point.is_some(), mask & 2 != 0);
        assert_eq!(patch.point_velocity.is_some(), mask & 4 != 0);
    }
}

#[test]
fn wrong_shapes_do_not_parse() {
    parse_err::<SampleJson>(r#"{"t_ns": 1, "gyro": [0, 0]}"#);
    parse_err::<SampleJson>(r#"{"t_ns": 1, "gyro": [0, 0, 0, 0]}"#);
    parse_err::<SampleJson>(r#"{"t_ns": 1}"#);
    parse_err::<SampleJson>(r#"{"gyro": [0, 0, 0]}"#);
    parse_err::<SampleJson>(r#"{"t_ns": -1, "gyro": [0, 0, 0]}"#);
    parse_err::<SampleJson>(r#"{"t_ns": 1.5, "gyro": [0, 0, 0]}"#);
    parse_err::<SampleJson>(r#"{"t_ns": "1", "gyro": [0, 0, 0]}"#);
    // One past u64::MAX.
    parse_err::<SampleJson>(r#"{"t_ns": 18446744073709551616, "gyro": [0, 0, 0]}"#);
    parse_err::<StreamConfigRequest>(r#"{"initial_attitude": [0, 0, 1]}"#);
    parse_err::<SamplesRequest>(r#"{"samples": {"t_ns": 1, "gyro": [0, 0, 0]}}"#);
}

#[test]
fn t_ns_uses_the_full_u64_range() {
    let s: SampleJson = round_trip(r#"{"t_ns": 18446744073709551615, "gyro": [0, 0, 0]}"#);
    assert_eq!(s.t_ns, u64::MAX);
}

/// What serde_json does with numbers an f64 cannot hold: it refuses them, so a JSON
/// body never yields an infinite or NaN rate (the 422 "non-finite" case can only
/// come from protobuf or shared memory, where `all_finite` checks it).
#[test]
fn json_numbers_that_overflow_f64_are_rejected_not_read_as_infinity() {
    for big in ["1e999", "-1e999", "1.8e308"] {
        let text = format!(r#"{{"t_ns": 1, "gyro": [{big}, 0, 0]}}"#);
        let err = parse_err::<SampleJson>(&text);
        assert!(err.contains("number out of range"), "{big}: {err}");
    }
    for literal in ["NaN", "Infinity", "-Infinity", "inf", "nan"] {
        let text = format!(r#"{{"t_ns": 1, "gyro": [{literal}, 0, 0]}}"#);
        parse_err::<SampleJson>(&text);
    }
    // Just below the overflow threshold and underflow are ordinary finite numbers.
    let s: SampleJson =
        serde_json::from_str(r#"{"t_ns": 1, "gyro": [1.7e308, 1e-999, -0.0]}"#).expect("parses");
    assert_eq!(s.gyro, [1.7e308, 0.0, 0.0]);
    assert!(SamplesRequest { samples: vec![s] }.all_finite().is_ok());
}

#[test]
fn all_finite_names_the_offending_value() {
    let mut req = SamplesRequest {
        samples: vec![
            SampleJson {
                t_ns: 1,
                gyro: [0.0; 3],
                acc: None,
                mag: None,
            },
            SampleJson {
                t_ns: 2,
                gyro: [0.0, 0.0, f64::INFINITY],
                acc: None,
                mag: None,
            },
        ],
    };
    assert_eq!(req.all_finite(), Err(NonFinite::in_sample(1, "gyro[2]")));
    req.samples[1].gyro[2] = 1.0;
    assert_eq!(req.all_finite(), Ok(()));

    let cfg = StreamConfigRequest {
        body: Some(BodyPatch {
            point: Some([0.0, f64::NAN, 0.0]),
            ..Default::default()
        }),
        ..Default::default()
    };
    assert_eq!(cfg.all_finite(), Err(NonFinite::in_field("body.point")));
    let cfg = StreamConfigRequest {
        history_s: Some(f64::NEG_INFINITY),
        ..Default::default()
    };
    assert_eq!(cfg.all_finite(), Err(NonFinite::in_field("history_s")));
    let patch = BodyPatch {
        mass: Some(f64::NAN),
        ..Default::default()
    };
    assert_eq!(patch.all_finite(), Err(NonFinite::in_field("mass")));
}

fn sample_description() -> StreamDescription {
    StreamDescription {
        id: "imu.1".into(),
        config: StreamConfig {
            initial_attitude: Some([0.0, 0.0, 0.0, 1.0]),
            gyro_frame: GyroFrame::World,
            integrator: Integrator::Exp,
            max_rate: 50.0,
            max_gap_s: 0.5,
            history_s: 10.0,
            body: Body {
                mass: 2.0,
                point: [1.0, 0.0, 0.0],
                point_velocity: [0.0; 3],
            },
            estimator: Default::default(),
            gyro_bias: [0.0; 3],
            estimate_bias: false,
            rate_sample: Default::default(),
        },
        shm_key: u64::MAX - 1,
        counters: Counters {
            accepted: 10,
            rejected: BTreeMap::from([
                ("non_finite".to_owned(), 2),
                ("over_max_rate".to_owned(), 1),
            ]),
            gaps: 1,
            samples: 7,
        },
    }
}

#[test]
fn stream_description_shape() {
    let d = sample_description();
    let expected = json!({
        "id": "imu.1",
        "config": {
            "initial_attitude": [0.0, 0.0, 0.0, 1.0],
            "gyro_frame": "world",
            "integrator": "exp",
            "max_rate": 50.0,
            "max_gap_s": 0.5,
            "history_s": 10.0,
            "body": {"mass": 2.0, "point": [1.0, 0.0, 0.0], "point_velocity": [0.0, 0.0, 0.0]},
            "estimator": "gyro",
            "gyro_bias": [0.0, 0.0, 0.0],
            "estimate_bias": false,
            "rate_sample": "instant"
        },
        "shm_key": 18446744073709551614u64,
        "counters": {"accepted": 10, "rejected": {"non_finite": 2, "over_max_rate": 1}, "gaps": 1, "samples": 7}
    });
    assert_json_eq(&serde_json::to_value(&d).expect("writes"), &expected);
    let back: StreamDescription = round_trip(&expected.to_string());
    assert_eq!(back, d);
    // The echoed config can be sent back as a PUT body.
    let put: StreamConfigRequest =
        serde_json::from_value(expected["config"].clone()).expect("config is a valid PUT body");
    assert_eq!(put.gyro_frame, Some(GyroFrame::World));

    let list: StreamList = round_trip(&json!({"streams": [expected]}).to_string());
    assert_eq!(list.streams, vec![d]);
    round_trip::<StreamList>(r#"{"streams": []}"#);
}

#[test]
fn attitude_t_ns_is_null_before_the_first_sample() {
    let doc = AttitudeDoc {
        t_ns: None,
        quaternion: [0.0, 0.0, 0.0, 1.0],
        matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        euler: Euler {
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.0,
        },
        angular_velocity: [0.0; 3],
        samples: 0,
        gyro_bias: None,
        gyro_bias_sigma: None,
        rest: None,
        mag_disturbed: None,
        orientation_covariance: None,
    };
    let v = serde_json::to_value(doc).expect("writes");
    assert_eq!(v["t_ns"], Value::Null);
    // The v1 members and the five of v1.1 (written as null, never left out).
    assert_eq!(v.as_object().map(|o| o.len()), Some(11));
    assert_eq!(v["orientation_covariance"], Value::Null);
    let back: AttitudeDoc = serde_json::from_value(v).expect("reads");
    assert_eq!(back, doc);
}

#[test]
fn multi_ingest_response_reports_each_batch_in_order() {
    let ok = BatchOutcome::accepted(
        "a",
        IngestResponse {
            accepted: 3,
            t_ns: Some(30),
            attitude: [0.0, 0.0, 0.0, 1.0],
        },
    );
    let failed = BatchOutcome::failed(
        "b",
        Problem::new(409, "Non-increasing time", "t_ns 5 is not after 7").with_index(0),
    );
    let res = MultiIngestResponse {
        results: vec![ok, failed],
    };
    let expected = json!({"results": [
        {"stream": "a", "status": 200, "accepted": 3, "t_ns": 30, "attitude": [0.0, 0.0, 0.0, 1.0]},
        {"stream": "b", "type": "about:blank", "title": "Non-increasing time", "status": 409,
         "detail": "t_ns 5 is not after 7", "index": 0}
    ]});
    assert_json_eq(&serde_json::to_value(&res).expect("writes"), &expected);
    let back: MultiIngestResponse = round_trip(&expected.to_string());
    assert_eq!(back, res);
    assert_eq!(
        back.results
            .iter()
            .map(BatchOutcome::status)
            .collect::<Vec<_>>(),
        [200, 409]
    );
}

#[test]
fn problem_has_the_rfc_9457_members_and_extensions() {
    assert_eq!(Problem::CONTENT_TYPE, "application/problem+json");
    let p = Problem::new(
        422,
        "Time outside history",
        "t_ns 5 is before the kept range",
    )
    .with_type("https://example.invalid/problems/out-of-range")
    .with_instance("/v1/streams/imu.1/attitude")
    .with_extension("range", json!({"from_t_ns": 10, "to_t_ns": 20}))
    .with_extension("status", 500);
    let expected = json!({
        "type": "https://example.invalid/problems/out-of-range",
        "title": "Time outside history",
        "status": 422,
        "detail": "t_ns 5 is before the kept range",
        "instance": "/v1/streams/imu.1/attitude",
        "range": {"from_t_ns": 10, "to_t_ns": 20}
    });
    assert_json_eq(&serde_json::to_value(&p).expect("writes"), &expected);
    assert_eq!(round_trip::<Problem>(&expected.to_string()), p);

    // Only `status` is required when reading; `type` defaults to about:blank.
    let minimal: Problem = serde_json::from_str(r#"{"status": 500}"#).expect("parses");
    assert_eq!(minimal.type_uri, "about:blank");
    // A client can tell which sample was wrong.
    let with_errors: Problem = serde_json::from_str(
        r#"{"status": 422, "title": "t", "detail": "d", "type": "about:blank", "index": 3,
            "errors": [{"index": 3, "field": "gyro[1]"}]}"#,
    )
    .expect("parses");
    assert_eq!(with_errors.index, Some(3));
    assert_eq!(with_errors.extensions["errors"][0]["field"], "gyro[1]");
}

#[test]
fn attitude_query_reads_t_ns() {
    let q: AttitudeQuery = serde_json::from_str(r#"{"t_ns": 12}"#).expect("parses");
    assert_eq!(q.t_ns, Some(12));
    assert_eq!(round_trip::<AttitudeQuery>("{}"), AttitudeQuery::default());
}
