//! `orient-load replay`: a ROS 2 bag made here with the Python `mcap` and
//! `mcap-ros2-support` packages (CDR `sensor_msgs/msg/Imu` with the real
//! message definitions) from a BROAD recording, replayed into the real
//! daemon, gives the attitudes of a direct POST of the same CSV (a duplicate
//! and an out-of-order stamp in the bag are reported and skipped), also with
//! a `sensor_msgs/msg/MagneticField` topic into a `marg` stream; an
//! orientd recording replayed into a second daemon recreates the stream with
//! its configuration and matches every recorded attitude exactly.

use crate::pyenv;
use crate::support::{Orientd, bin, shared_data};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;

/// One row of a BROAD CSV: `t_ns`, gyro (rad/s), acc (m/s²), mag (µT).
struct Row {
    t_ns: u64,
    gyro: [f64; 3],
    acc: [f64; 3],
    mag_ut: [f64; 3],
}

/// The rows of a BROAD CSV.
fn broad_rows(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).expect("read the CSV");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let t = col("t_ns");
    let cols = |p: &str| {
        [
            col(&format!("{p}_x")),
            col(&format!("{p}_y")),
            col(&format!("{p}_z")),
        ]
    };
    let (g, a, m) = (cols("gyr"), cols("acc"), cols("mag"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let v = |c: [usize; 3]| c.map(|i| f[i].parse::<f64>().expect("number"));
            Row {
                t_ns: f[t].parse().expect("t_ns"),
                gyro: v(g),
                acc: v(a),
                mag_ut: v(m),
            }
        })
        .collect()
}

/// `(t_ns, gyro)` of a BROAD CSV.
fn broad(path: &Path) -> Vec<(u64, [f64; 3])> {
    broad_rows(path).iter().map(|r| (r.t_ns, r.gyro)).collect()
}

/// Writes a ROS 2 bag: `/imu/data` Imu messages from the CSV, stamps from
/// `t_ns` (+ 1e9 s, a plausible epoch), with row 100 written twice and row
/// 150 again after row 200; with a third argument `mag`, after each Imu
/// message a `/imu/mag` MagneticField message of the same row and stamp (the
/// CSV's µT as tesla).
const MAKE_BAG: &str = r#"
import csv, sys
from mcap_ros2.writer import Writer

SEP = "\n" + "=" * 80 + "\n"
HEADER = """MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id""" + SEP + """MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec"""
VECTOR3 = """MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""
QUATERNION = """MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""
IMU = SEP.join(["""std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance""", HEADER, QUATERNION, VECTOR3])
MAG = SEP.join(["""std_msgs/Header header
geometry_msgs/Vector3 magnetic_field
float64[9] magnetic_field_covariance""", HEADER, VECTOR3])

src, out = sys.argv[1], sys.argv[2]
with_mag = sys.argv[3:] == ["mag"]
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
    mag_schema = w.register_msgdef("sensor_msgs/msg/MagneticField", MAG)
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
        if with_mag:
            mag = {
                "header": msg["header"],
                "magnetic_field": {k: float(r["mag_" + k]) * 1e-6 for k in "xyz"},
                "magnetic_field_covariance": [0.0] * 9,
            }
            w.write_message(topic="/imu/mag", schema=mag_schema, message=mag, log_time=t, publish_time=t)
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
    let samples: Vec<Value> = s
        .iter()
        .map(|(t, g)| json!({"t_ns": t, "gyro": g}))
        .collect();
    post_json(http, base, id, &samples);
}

fn post_json(http: &reqwest::blocking::Client, base: &str, id: &str, samples: &[Value]) {
    for chunk in samples.chunks(5000) {
        let r = http
            .post(format!("{base}/v1/streams/{id}/samples"))
            .json(&json!({ "samples": chunk }))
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

/// Creates the stream `id` with `config` (201).
fn put_new(http: &reqwest::blocking::Client, base: &str, id: &str, config: &Value) {
    let r = http
        .put(format!("{base}/v1/streams/{id}"))
        .json(config)
        .send()
        .expect("PUT");
    assert_eq!(r.status().as_u16(), 201);
}

/// Runs a replay that must pass, with `--json REPORT`, and reads the report.
fn replay_ok(args: &[&str], report: &Path) -> (Value, String) {
    let mut all = args.to_vec();
    all.extend(["--json", report.to_str().unwrap()]);
    let (code, out) = replay(&all);
    assert_eq!(code, Some(0), "{out}");
    let rep = serde_json::from_str(&std::fs::read_to_string(report).expect("report")).unwrap();
    (rep, out)
}

/// Streams `a` and `b` have the same attitude now, and the same kept history
/// sample by sample over the 5 s before `last_t_ns`.
fn assert_same_streams(
    http: &reqwest::blocking::Client,
    base: &str,
    a: &str,
    b: &str,
    last_t_ns: u64,
) {
    let attitude = |id: &str| get(http, format!("{base}/v1/streams/{id}/attitude"));
    assert_eq!(attitude(a), attitude(b));
    let from = last_t_ns - 5_000_000_000;
    let history = |id: &str| {
        get(
            http,
            format!("{base}/v1/streams/{id}/history?from_t_ns={from}"),
        )
    };
    let ha = history(a);
    assert!(ha["samples"].as_array().unwrap().len() > 1000);
    assert_eq!(ha, history(b));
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
    put_new(&http, &base, "direct", &config);
    let shifted: Vec<(u64, [f64; 3])> = rows.iter().map(|&(t, g)| (t + EPOCH_NS, g)).collect();
    post_all(&http, &base, "direct", &shifted);

    let (rep, _) = replay_ok(
        &[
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
        ],
        &dir.path().join("replay.json"),
    );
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
    assert_same_streams(&http, &base, "ros.imu", "direct", shifted.last().unwrap().0);
    assert!(d.sigterm().success());
}

/// A bag with Imu and MagneticField topics replays into one `marg` stream
/// whose attitudes are those of the same samples (gyro, acc, mag in tesla)
/// posted directly; the repeated and the out-of-order stamps are skipped on
/// both topics.
#[test]
fn a_ros2_bag_with_a_magnetometer_topic_replays_into_one_marg_stream() {
    let Some(csv) = shared_data("broad/02_undisturbed_slow_rotation_B.csv") else {
        return;
    };
    let Some(py) = pyenv::python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let bag = dir.path().join("marg.mcap");
    pyenv::run(
        &py,
        MAKE_BAG,
        &[csv.to_str().unwrap(), bag.to_str().unwrap(), "mag"],
    );
    let rows = broad_rows(&csv);
    let mut d = Orientd::start(
        &dir.path().join("data"),
        &["--no-shm", "--durability", "none"],
    );
    let http = reqwest::blocking::Client::new();
    let base = d.base();
    let config = json!({"estimator": "marg", "max_gap_s": 1.0});
    put_new(&http, &base, "direct", &config);
    let samples: Vec<Value> = rows
        .iter()
        .map(|r| {
            json!({"t_ns": r.t_ns + EPOCH_NS, "gyro": r.gyro, "acc": r.acc,
                   "mag": r.mag_ut.map(|m| m * 1e-6)})
        })
        .collect();
    post_json(&http, &base, "direct", &samples);

    let report = dir.path().join("replay.json");
    let (bag, config) = (bag.to_str().unwrap(), config.to_string());
    let args = [bag, "--url", &base, "--batch", "500", "--config", &config];
    let (rep, out) = replay_ok(&args, &report);
    assert!(out.contains("magnetometer readings"), "{out}");
    assert_eq!(rep["kind"], "ros2");
    assert_eq!(rep["streams"].as_object().unwrap().len(), 1, "{rep}");
    let s = &rep["streams"]["imu.data"];
    assert_eq!(s["samples"].as_u64(), Some(rows.len() as u64), "{rep}");
    assert_eq!(s["mag_samples"].as_u64(), Some(rows.len() as u64), "{rep}");
    assert_eq!(s["mag_dropped"], 0, "{rep}");
    assert_eq!(
        s["skipped"], 4,
        "a duplicate and an out-of-order stamp on each topic"
    );
    let notes = s["notes"].to_string();
    assert!(
        notes.contains("MagneticField stamp") && notes.contains("Imu stamp"),
        "{notes}"
    );
    assert_eq!(s["rejected_batches"], 0);
    let last = EPOCH_NS + rows.last().unwrap().t_ns;
    assert_same_streams(&http, &base, "imu.data", "direct", last);
    let direct = get(&http, format!("{base}/v1/streams/direct/attitude"));
    assert!(
        direct["mag_disturbed"].is_boolean(),
        "a marg stream: {direct}"
    );

    // Only the Imu topic chosen: its magnetometer topic is not replayed, and
    // the stream ends elsewhere without it.
    let (rep, _) = replay_ok(
        &[&args[..], &["--topic", "/imu/data", "--stream", "imu.only"]].concat(),
        &report,
    );
    assert_eq!(rep["streams"]["imu.only"]["mag_samples"], 0, "{rep}");
    let only = get(&http, format!("{base}/v1/streams/imu.only/attitude"));
    assert_ne!(only["quaternion"], direct["quaternion"]);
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
    // The replayed stream's config is the recorded one exactly, its
    // `initial_attitude` included (`normalize` is idempotent to the bit).
    let replayed_config = get(&http, format!("{}/v1/streams/broad.02", b.base()))["config"].clone();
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
