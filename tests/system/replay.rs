//! `orient-load replay`: a ROS 2 bag made here with the Python `mcap` and
//! `mcap-ros2-support` packages (CDR `sensor_msgs/msg/Imu` with the real
//! message definitions) from a BROAD recording, replayed into the real
//! daemon, gives the attitudes of a direct POST of the same CSV (a duplicate
//! and an out-of-order stamp in the bag are reported and skipped); an
//! orientd recording replayed into a second daemon recreates the stream with
//! its configuration and matches every recorded attitude exactly.

use crate::pyenv;
use crate::support::{Orientd, bin, shared_data};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;

/// `(t_ns, gyro)` of a BROAD CSV.
fn broad(path: &Path) -> Vec<(u64, [f64; 3])> {
    let text = std::fs::read_to_string(path).expect("read the CSV");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (t, x, y, z) = (col("t_ns"), col("gyr_x"), col("gyr_y"), col("gyr_z"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = |i: usize| f[i].parse::<f64>().expect("number");
            (f[t].parse().expect("t_ns"), [n(x), n(y), n(z)])
        })
        .collect()
}

/// Writes a ROS 2 bag: `/imu/data` Imu messages from the CSV, stamps from
/// `t_ns` (+ 1e9 s, a plausible epoch), with row 100 written twice and row
/// 150 again after row 200.
const MAKE_BAG: &str = r#"
import csv, sys
from mcap_ros2.writer import Writer

IMU = """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""

src, out = sys.argv[1], sys.argv[2]
rows = list(csv.DictReader(open(src)))
order = []
for i in range(len(rows)):
    order.append(i)
    if i == 100:
        order.append(100)
    if i == 200:
        order.append(150)
with open(out, "wb") as f:
    w = Writer(f)
    schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU)
    for i in order:
        r = rows[i]
        t = int(r["t_ns"]) + 1_000_000_000 * 1_000_000_000
        msg = {
            "header": {"stamp": {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": "imu_link"},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": [-1.0] + [0.0] * 8,
            "angular_velocity": {"x": float(r["gyr_x"]), "y": float(r["gyr_y"]), "z": float(r["gyr_z"])},
            "angular_velocity_covariance": [0.0] * 9,
            "linear_acceleration": {"x": float(r["acc_x"]), "y": float(r["acc_y"]), "z": float(r["acc_z"])},
            "linear_acceleration_covariance": [0.0] * 9,
        }
        w.write_message(topic="/imu/data", schema=schema, message=msg, log_time=t, publish_time=t)
    w.finish()
print(len(order))
"#;

/// Copies an MCAP file, turning the third attitude document's quaternion
/// by about 2e-6 rad about x.
const TAMPER: &str = r#"
import json, math, sys
from mcap.reader import make_reader
from mcap.writer import Writer, CompressionType

src, dst = sys.argv[1], sys.argv[2]
with open(src, "rb") as f, open(dst, "wb") as g:
    r = make_reader(f)
    w = Writer(g, compression=CompressionType.ZSTD)
    w.start()
    schemas, channels = {}, {}
    seen = 0
    for schema, channel, m in r.iter_messages(log_time_order=False):
        if schema.id not in schemas:
            schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
        if channel.id not in channels:
            channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata)
        data = m.data
        if channel.topic.endswith("/attitude"):
            seen += 1
            if seen == 3:
                doc = json.loads(data)
                x, y, z, qw = doc["quaternion"]
                h = 1e-6  # half the angle
                c, s = math.cos(h), math.sin(h)
                # q * (s, 0, 0, c)
                doc["quaternion"] = [qw*s + x*c, y*c + z*s, z*c - y*s, qw*c - x*s]
                data = json.dumps(doc).encode()
        w.add_message(channels[channel.id], m.log_time, data, m.publish_time, m.sequence)
    w.finish()
"#;

const EPOCH_NS: u64 = 1_000_000_000 * 1_000_000_000;

fn get(http: &reqwest::blocking::Client, url: String) -> Value {
    let r = http.get(&url).send().expect("GET");
    assert!(r.status().is_success(), "GET {url}: {}", r.status());
    r.json().expect("json")
}

fn post_all(http: &reqwest::blocking::Client, base: &str, id: &str, s: &[(u64, [f64; 3])]) {
    for chunk in s.chunks(5000) {
        let body = json!({"samples": chunk.iter().map(|(t, g)| json!({"t_ns": t, "gyro": g})).collect::<Vec<_>>()});
        let r = http
            .post(format!("{base}/v1/streams/{id}/samples"))
            .json(&body)
            .send()
            .expect("POST");
        assert_eq!(r.status().as_u16(), 200, "{}", r.text().unwrap_or_default());
    }
}

fn replay(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(bin("orient-load"))
        .arg("replay")
        .args(args)
        .output()
        .expect("run orient-load replay");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code(), text)
}

#[test]
fn a_ros2_bag_replays_as_the_same_samples_posted_directly() {
    let Some(csv) = shared_data("broad/02_undisturbed_slow_rotation_B.csv") else {
        return;
    };
    let Some(py) = pyenv::python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = dir.path().join("imu.mcap");
    let written = pyenv::run(
        &py,
        MAKE_BAG,
        &[csv.to_str().unwrap(), bag.to_str().unwrap()],
    );
    let rows = broad(&csv);
    assert_eq!(written.trim().parse::<usize>().unwrap(), rows.len() + 2);

    let mut d = Orientd::start(
        &dir.path().join("data"),
        &["--no-shm", "--durability", "none"],
    );
    let http = reqwest::blocking::Client::new();
    let base = d.base();
    let config = json!({"integrator": "coning", "max_gap_s": 1.0});
    let r = http
        .put(format!("{base}/v1/streams/direct"))
        .json(&config)
        .send()
        .expect("PUT");
    assert_eq!(r.status().as_u16(), 201);
    let shifted: Vec<(u64, [f64; 3])> = rows.iter().map(|&(t, g)| (t + EPOCH_NS, g)).collect();
    post_all(&http, &base, "direct", &shifted);

    let report = dir.path().join("replay.json");
    let (code, out) = replay(&[
        bag.to_str().unwrap(),
        "--url",
        &base,
        "--topic",
        "/imu/data",
        "--stream",
        "ros.imu",
        "--batch",
        "500",
        "--config",
        &config.to_string(),
        "--json",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{out}");
    let rep: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).unwrap();
    assert_eq!(rep["kind"], "ros2");
    let s = &rep["streams"]["ros.imu"];
    assert_eq!(s["samples"].as_u64(), Some(rows.len() as u64), "{rep}");
    assert_eq!(s["skipped"], 2, "the duplicate and the out-of-order stamp");
    let notes = s["notes"].to_string();
    assert!(
        notes.contains("repeats") && notes.contains("is before"),
        "{notes}"
    );
    assert_eq!(s["rejected_batches"], 0);

    // The same attitude as the direct POST: now, and sample by sample over
    // the kept history.
    let a = get(&http, format!("{base}/v1/streams/ros.imu/attitude"));
    let b = get(&http, format!("{base}/v1/streams/direct/attitude"));
    assert_eq!(a, b);
    let from = shifted.last().unwrap().0 - 5_000_000_000;
    let ha = get(
        &http,
        format!("{base}/v1/streams/ros.imu/history?from_t_ns={from}"),
    );
    let hb = get(
        &http,
        format!("{base}/v1/streams/direct/history?from_t_ns={from}"),
    );
    assert!(ha["samples"].as_array().unwrap().len() > 1000);
    assert_eq!(ha, hb);
    assert!(d.sigterm().success());
}

#[test]
fn an_orientd_recording_replays_into_a_fresh_stream_with_the_same_attitudes() {
    let Some(csv) = shared_data("broad/02_undisturbed_slow_rotation_B.csv") else {
        return;
    };
    let rows = broad(&csv);
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = dir.path().join("rec");
    let mut a = Orientd::start(
        &dir.path().join("a"),
        &[
            "--no-shm",
            "--durability",
            "none",
            "--record",
            rec.to_str().unwrap(),
        ],
    );
    let http = reqwest::blocking::Client::new();
    let config =
        json!({"integrator": "euler", "initial_attitude": [0.1, 0.2, 0.3, 0.9], "max_gap_s": 0.5});
    let r = http
        .put(format!("{}/v1/streams/broad.02", a.base()))
        .json(&config)
        .send()
        .expect("PUT");
    assert_eq!(r.status().as_u16(), 201);
    // Batches of 700 (so many attitudes are recorded).
    for chunk in rows.chunks(700) {
        post_all(&http, &a.base(), "broad.02", chunk);
    }
    let recorded_final = get(&http, format!("{}/v1/streams/broad.02/attitude", a.base()));
    let recorded_config = get(&http, format!("{}/v1/streams/broad.02", a.base()))["config"].clone();
    assert!(a.sigterm().success());
    let files: Vec<PathBuf> = std::fs::read_dir(&rec)
        .expect("recording dir")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");

    let mut b = Orientd::start(&dir.path().join("b"), &["--no-shm", "--durability", "none"]);
    let report = dir.path().join("replay.json");
    let (code, out) = replay(&[
        files[0].to_str().unwrap(),
        "--url",
        &b.base(),
        "--json",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{out}");
    let rep: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).unwrap();
    assert_eq!(rep["kind"], "orientd");
    let s = &rep["streams"]["broad.02"];
    assert_eq!(s["samples"].as_u64(), Some(rows.len() as u64), "{rep}");
    assert_eq!(s["creates"], 1);
    assert!(
        s["attitudes_checked"].as_u64().unwrap() >= 2,
        "recorded attitudes were compared: {rep}"
    );
    assert_eq!(s["attitudes_unmatched"], 0, "{rep}");
    assert_eq!(s["max_difference_rad"], 0.0, "{rep}");
    // The replayed stream's config is the recorded one, except that its
    // `initial_attitude` went through the PUT's normalisation a second time,
    // which is not idempotent to the last bit (a few ulps; noted as an open
    // point): that member is compared to 1e-15, everything else exactly.
    let mut replayed_config =
        get(&http, format!("{}/v1/streams/broad.02", b.base()))["config"].clone();
    let mut recorded_config = recorded_config;
    let q_rep = replayed_config["initial_attitude"].take();
    let q_rec = recorded_config["initial_attitude"].take();
    for k in 0..4 {
        let (x, y) = (q_rep[k].as_f64().expect("q"), q_rec[k].as_f64().expect("q"));
        assert!((x - y).abs() <= 1e-15, "initial_attitude[{k}]: {x} vs {y}");
    }
    assert_eq!(replayed_config, recorded_config);
    assert_eq!(
        get(&http, format!("{}/v1/streams/broad.02/attitude", b.base())),
        recorded_final
    );

    // A recording with one attitude changed fails the check, naming the
    // difference.
    let Some(py) = pyenv::python() else { return };
    let tampered = dir.path().join("tampered.mcap");
    pyenv::run(
        &py,
        TAMPER,
        &[files[0].to_str().unwrap(), tampered.to_str().unwrap()],
    );
    let (code, out) = replay(&[
        tampered.to_str().unwrap(),
        "--url",
        &b.base(),
        "--json",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{out}");
    let rep: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).unwrap();
    let d = rep["streams"]["broad.02"]["max_difference_rad"]
        .as_f64()
        .unwrap();
    assert!(d > 1e-7 && d < 1e-4, "{rep}");

    // Nothing to replay on a topic the file does not have.
    let (code, out) = replay(&[
        files[0].to_str().unwrap(),
        "--url",
        &b.base(),
        "--topic",
        "/nothing",
    ]);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("no orientd samples"), "{out}");
    assert!(b.sigterm().success());
}
