//! The JSON examples of CONTRACT.md, copied word for word, must parse into the wire
//! types and round-trip; a drift check fails when the contract's text changes.
//!
//! Some examples are not JSON as written: the `PUT` body carries `//` comments and
//! the others use placeholders (`[x,y,z,w]`, `[..]`, `N`, `...`). Each example lists
//! the substitutions that turn it into the concrete document a client would send;
//! everything else is parsed exactly as the contract shows it.

use crate::common::round_trip;
use orient_wire::json::{
    AttitudeDoc, Estimator, ForcesDoc, GyroFrame, IngestResponse, Integrator, MultiSamplesRequest,
    Problem, RateSample, SamplesRequest, StreamConfig, StreamConfigRequest,
};

/// One example: its text exactly as in CONTRACT.md and the edits that make it JSON.
struct Example {
    verbatim: &'static str,
    substitutions: &'static [(&'static str, &'static str)],
}

impl Example {
    fn concrete(&self) -> String {
        let mut text = strip_line_comments(self.verbatim);
        for (from, to) in self.substitutions {
            assert!(text.contains(from), "placeholder {from:?} not in {text}");
            text = text.replace(from, to);
        }
        text
    }
}

/// Drops `// ...` to the end of each line (none of the examples has `//` in a string).
fn strip_line_comments(text: &str) -> String {
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(l))
        .collect::<Vec<_>>()
        .join("\n")
}

const PUT_STREAM: Example = Example {
    verbatim: r#"{ "initial_attitude": [0,0,0,1],
  "gyro_frame": "body",            // or "world": the frame the rate is expressed in
  "integrator": "coning",          // "euler" | "exp" | "coning"
  "max_rate": 100.0,               // rad/s; a sample above it is rejected (422)
  "max_gap_s": 1.0,                // a larger gap is not integrated across (see below)
  "history_s": 10.0,               // how far back time queries reach
  "body": { "mass": 1.0, "point": [0,0,0], "point_velocity": [0,0,0] } }"#,
    substitutions: &[],
};

/// The v1.1 fields of the `PUT` body ("Estimation").
const PUT_ESTIMATION: Example = Example {
    verbatim: r#"{ "estimator": "gyro",            // "gyro" (default) | "imu" | "marg"
  "gyro_bias": [0, 0, 0],         // rad/s, subtracted from every rate; the start value when estimated
  "estimate_bias": false,         // default: false for "gyro", true for "imu" and "marg"
  "rate_sample": "instant" }      // "instant" (default for "gyro") | "mean" (default for "imu", "marg")"#,
    substitutions: &[],
};

/// The `PUT` example with the v1.1 fields: a complete configuration, as a
/// stream's description echoes it.
fn put_stream_v11() -> String {
    let v1 = PUT_STREAM.concrete();
    let est = PUT_ESTIMATION.concrete();
    let v1 = v1.trim_end().strip_suffix('}').expect("an object");
    let est = est.trim_start().strip_prefix('{').expect("an object");
    format!("{v1},{est}")
}

const SAMPLES: Example = Example {
    verbatim: r#"{"samples": [{"t_ns": 1000000, "gyro": [wx, wy, wz]}, ...]}"#,
    substitutions: &[
        ("[wx, wy, wz]", "[0.1, -0.2, 0.3]"),
        (", ...]", r#", {"t_ns": 2000000, "gyro": [0, 0, 1e-3]}]"#),
    ],
};

const INGEST_OK: Example = Example {
    verbatim: r#"{"accepted": N, "t_ns": LAST, "attitude": [x,y,z,w]}"#,
    substitutions: &[
        ("N", "2"),
        ("LAST", "2000000"),
        ("[x,y,z,w]", "[0,0,0.6,0.8]"),
    ],
};

const MULTI_SAMPLES: Example = Example {
    verbatim: r#"{"batches": [{"stream": "id", "samples": [...]}, ...]}"#,
    substitutions: &[
        ("[...]", r#"[{"t_ns": 5, "gyro": [1, 2, 3]}]"#),
        (", ...]", r#", {"stream": "imu.2", "samples": []}]"#),
    ],
};

const ATTITUDE: Example = Example {
    verbatim: r#"{ "t_ns": 0, "quaternion": [x,y,z,w], "matrix": [[..],[..],[..]],
  "euler": {"roll":0,"pitch":0,"yaw":0}, "angular_velocity": [..], "samples": 0 }"#,
    substitutions: &[
        ("[x,y,z,w]", "[0,0,0,1]"),
        ("[[..],[..],[..]]", "[[1,0,0],[0,1,0],[0,0,1]]"),
        ("[..]", "[0,0,0]"),
    ],
};

const FORCES: Example = Example {
    verbatim: r#"{ "t_ns": 0, "mass": 1.0, "point": [..], "point_velocity": [..],
  "angular_velocity": [..], "angular_acceleration": [..],
  "body":  {"centrifugal": [..], "coriolis": [..], "euler": [..], "total": [..]},
  "world": {"centrifugal": [..], "coriolis": [..], "euler": [..], "total": [..]} }"#,
    substitutions: &[("[..]", "[0.5,-1,2]")],
};

const PROBLEM: Example = Example {
    verbatim: r#"{"type": "...", "title": "...", "status": 409, "detail": "t_ns 5 is not after 7"}"#,
    substitutions: &[],
};

const ALL: [(&str, &Example); 8] = [
    ("PUT /v1/streams/{id}", &PUT_STREAM),
    ("PUT /v1/streams/{id}, estimation", &PUT_ESTIMATION),
    ("samples", &SAMPLES),
    ("ingest 200", &INGEST_OK),
    ("POST /v1/samples", &MULTI_SAMPLES),
    ("attitude", &ATTITUDE),
    ("forces", &FORCES),
    ("problem", &PROBLEM),
];

/// Contract drift: each example above is still in CONTRACT.md word for word. The
/// contract lives in `shared/` beside the repository (`../shared` from its root);
/// CI always has it, a checkout elsewhere may not, and then only CI checks.
#[test]
fn examples_are_copied_word_for_word_from_the_contract() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/CONTRACT.md");
    let contract = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("skipping the contract drift check: {path}: {e}");
            return;
        }
        Err(e) => panic!("{path}: {e} (CI must have shared/ beside the repository)"),
    };
    for (name, example) in ALL {
        assert!(
            contract.contains(example.verbatim),
            "the {name} example is no longer in CONTRACT.md as copied here:\n{}",
            example.verbatim
        );
    }
}

#[test]
fn the_verbatim_put_body_is_not_json_because_of_its_comments() {
    // A client pasting the contract's example as is gets a 400: `//` is not JSON.
    assert!(serde_json::from_str::<StreamConfigRequest>(PUT_STREAM.verbatim).is_err());
}

#[test]
fn put_stream_example() {
    let req: StreamConfigRequest = round_trip(&PUT_STREAM.concrete());
    assert_eq!(req.initial_attitude, Some([0.0, 0.0, 0.0, 1.0]));
    assert_eq!(req.gyro_frame, Some(GyroFrame::Body));
    assert_eq!(req.integrator, Some(Integrator::Coning));
    assert_eq!(req.max_rate, Some(100.0));
    assert_eq!(req.max_gap_s, Some(1.0));
    assert_eq!(req.history_s, Some(10.0));
    let body = req.body.expect("body");
    assert_eq!(body.mass, Some(1.0));
    assert_eq!(body.point, Some([0.0; 3]));
    assert_eq!(body.point_velocity, Some([0.0; 3]));
    // With the v1.1 fields it is complete, so it is also a valid echoed config.
    let full: StreamConfig = round_trip(&put_stream_v11());
    assert_eq!(full.body.mass, 1.0);
    assert_eq!(full.estimator, Estimator::Gyro);
    // A v1 daemon's echo (no v1.1 fields) still reads, as a gyro stream.
    let v1: StreamConfig = serde_json::from_str(&PUT_STREAM.concrete()).expect("reads");
    assert_eq!(v1, full);
}

#[test]
fn put_estimation_example() {
    let req: StreamConfigRequest = round_trip(&PUT_ESTIMATION.concrete());
    assert_eq!(req.estimator, Some(Estimator::Gyro));
    assert_eq!(req.gyro_bias, Some([0.0; 3]));
    assert_eq!(req.estimate_bias, Some(false));
    assert_eq!(req.rate_sample, Some(RateSample::Instant));
}

#[test]
fn samples_example() {
    let req: SamplesRequest = round_trip(&SAMPLES.concrete());
    assert_eq!(req.samples.len(), 2);
    assert_eq!(req.samples[0].t_ns, 1_000_000);
    assert_eq!(req.samples[0].gyro, [0.1, -0.2, 0.3]);
}

#[test]
fn ingest_response_example() {
    let res: IngestResponse = round_trip(&INGEST_OK.concrete());
    assert_eq!(res.accepted, 2);
    assert_eq!(res.t_ns, Some(2_000_000));
    assert_eq!(res.attitude, [0.0, 0.0, 0.6, 0.8]);
}

#[test]
fn multi_samples_example() {
    let req: MultiSamplesRequest = round_trip(&MULTI_SAMPLES.concrete());
    assert_eq!(req.batches.len(), 2);
    assert_eq!(req.batches[0].stream, "id");
    assert_eq!(req.batches[0].samples[0].gyro, [1.0, 2.0, 3.0]);
    assert!(req.batches[1].samples.is_empty());
}

#[test]
fn attitude_example() {
    // v1.1 adds five members to every attitude document.
    let v11 = ATTITUDE.concrete().replace(
        r#""samples": 0 }"#,
        r#""samples": 0, "gyro_bias": [0,0,0], "gyro_bias_sigma": null, "rest": false,
  "mag_disturbed": false, "orientation_covariance": null }"#,
    );
    let doc: AttitudeDoc = round_trip(&v11);
    assert_eq!(doc.gyro_bias, Some([0.0; 3]));
    assert_eq!(doc.rest, Some(false));
    // The v1 document still reads (a client of an older daemon).
    let v1: AttitudeDoc = serde_json::from_str(&ATTITUDE.concrete()).expect("reads");
    assert_eq!((v1.gyro_bias, v1.rest), (None, None));
    assert_eq!(doc.t_ns, Some(0));
    assert_eq!(doc.quaternion, [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(doc.matrix[1], [0.0, 1.0, 0.0]);
    assert_eq!(
        (doc.euler.roll, doc.euler.pitch, doc.euler.yaw),
        (0.0, 0.0, 0.0)
    );
    assert_eq!(doc.samples, 0);
}

#[test]
fn forces_example() {
    let doc: ForcesDoc = round_trip(&FORCES.concrete());
    assert_eq!(doc.t_ns, Some(0));
    assert_eq!(doc.mass, 1.0);
    assert_eq!(doc.world.total, [0.5, -1.0, 2.0]);
    assert_eq!(doc.body.coriolis, [0.5, -1.0, 2.0]);
}

#[test]
fn problem_example() {
    let p: Problem = round_trip(&PROBLEM.concrete());
    assert_eq!(p.type_uri, "...");
    assert_eq!(p.status, 409);
    assert_eq!(p.detail, "t_ns 5 is not after 7");
    assert!(p.extensions.is_empty());
}
