//! `--record DIR`: the files are read back with the Python `mcap` reader
//! (and `protobuf`, from the schemas the files carry): every accepted batch is
//! there, nothing rejected is, files rotate at the size limit and are whole
//! after SIGTERM; after kill -9 the earlier files are whole and the last one
//! reads up to its last chunk, which holds everything sent a flush period
//! before the kill.

use crate::pyenv;
use crate::support::Orientd;
use serde_json::{Value, json};
use std::path::Path;
use std::time::Duration;

/// Reads every `.mcap` file of a directory (oldest first) and prints, as
/// JSON: per file whether it is complete (read with the seeking reader,
/// which needs the summary and footer) or up to where it reads (the stream
/// reader's records, chunks decompressed, until the first error); per stream the samples, attitudes and
/// transforms found, decoded with the schemas in the files.
const READ_DIR: &str = r#"
import json, os, sys
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from google.protobuf import descriptor_pb2, message_factory

classes = {}
def decoder(schema):
    if schema.name not in classes:
        fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        classes.update(message_factory.GetMessages(list(fds.file)))
    return classes[schema.name]

out = {"files": [], "streams": {}}
def stream(sid):
    return out["streams"].setdefault(sid, {"t_ns": [], "gyro": [], "attitudes": [], "transforms": [], "configs": []})

def take(schema, channel, message):
    topic = channel.topic
    sid = topic.split("/")[2]
    s = stream(sid)
    if topic.endswith("/samples"):
        assert schema.name == "orientd.v1.SampleBatch" and schema.encoding == "protobuf"
        b = decoder(schema).FromString(message.data)
        s["t_ns"] += list(b.t_ns)
        s["gyro"] += list(b.gyro)
        cfg = channel.metadata.get("orientd.config")
        if cfg not in s["configs"]:
            s["configs"].append(cfg)
    elif topic.endswith("/attitude"):
        assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
        s["attitudes"].append(json.loads(message.data))
    elif topic.endswith("/transform"):
        assert schema.name == "foxglove.FrameTransform" and schema.encoding == "protobuf"
        t = decoder(schema).FromString(message.data)
        r = t.rotation
        s["transforms"].append({"parent": t.parent_frame_id, "child": t.child_frame_id,
                                "q": [r.x, r.y, r.z, r.w]})

d = sys.argv[1]
names = sorted(n for n in os.listdir(d) if n.endswith(".mcap"))
for n in names:
    path = os.path.join(d, n)
    info = {"name": n, "size": os.path.getsize(path)}
    try:
        with open(path, "rb") as f:
            r = make_reader(f)
            summary = r.get_summary()
            assert summary is not None and summary.statistics is not None
            info["messages"] = summary.statistics.message_count
            count = 0
            for schema, channel, message in r.iter_messages(log_time_order=False):
                take(schema, channel, message)
                count += 1
            assert count == info["messages"]
            info["complete"] = True
    except Exception as e:
        info["complete"] = False
        info["error"] = repr(e)
        count = 0
        schemas, channels = {}, {}
        with open(path, "rb") as f:
            try:
                for rec in StreamReader(f, skip_magic=False).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        ch = channels[rec.channel_id]
                        take(schemas[ch.schema_id], ch, rec)
                        count += 1
            except Exception as e2:
                info["ends"] = repr(e2)
        info["messages"] = count
    out["files"].append(info)
print(json.dumps(out))
"#;

fn read_dir(py: &Path, dir: &Path) -> Value {
    let out = pyenv::run(py, READ_DIR, &[dir.to_str().expect("utf-8 path")]);
    serde_json::from_str(&out).expect("the reader's JSON")
}

/// `n` samples from `t0`, rates that change from sample to sample (so the
/// files do not compress to nothing).
fn samples(seed: u64, t0: u64, n: u64) -> Vec<(u64, [f64; 3])> {
    (0..n)
        .map(|k| {
            let i = (seed * 1_000_003 + k) as f64;
            let t = t0 + k * 3_500_000;
            (
                t,
                [
                    0.4 * (i * 0.013).sin() + 1e-4 * (i * 7.1).sin(),
                    0.3 * (i * 0.007).cos() + 1e-4 * (i * 5.3).cos(),
                    0.2 * (i * 0.011).sin() + 1e-4 * (i * 3.7).sin(),
                ],
            )
        })
        .collect()
}

/// POSTs the samples as JSON or, with `protobuf`, as a `SampleBatch` (which
/// the recorder writes as received rather than encoding it again).
fn post(
    http: &reqwest::blocking::Client,
    base: &str,
    id: &str,
    s: &[(u64, [f64; 3])],
    protobuf: bool,
) -> u16 {
    let req = http.post(format!("{base}/v1/streams/{id}/samples"));
    let req = if protobuf {
        let batch = orient_wire::pb::SampleBatch {
            t_ns: s.iter().map(|x| x.0).collect(),
            gyro: s.iter().flat_map(|x| x.1).collect(),
            ..Default::default()
        };
        req.header("content-type", "application/x-protobuf")
            .body(prost::Message::encode_to_vec(&batch))
    } else {
        req.json(&json!({"samples": s.iter().map(|(t, g)| json!({"t_ns": t, "gyro": g})).collect::<Vec<_>>()}))
    };
    req.send().expect("POST").status().as_u16()
}

fn put(http: &reqwest::blocking::Client, base: &str, id: &str, body: Value) {
    let r = http
        .put(format!("{base}/v1/streams/{id}"))
        .json(&body)
        .send()
        .expect("PUT");
    assert!(r.status().is_success(), "PUT {id}: {}", r.status());
}

fn as_u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_u64().expect("u64"))
        .collect()
}

fn as_f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("f64"))
        .collect()
}

/// A daemon recording into `rec` with files of 1 MiB.
fn start_recording(dir: &Path, rec: &Path) -> Orientd {
    Orientd::start(
        &dir.join("data"),
        &[
            "--no-shm",
            "--durability",
            "none",
            "--record",
            rec.to_str().unwrap(),
            "--record-max-mb",
            "1",
        ],
    )
}

#[test]
fn a_recording_holds_every_accepted_batch_and_is_whole_after_sigterm() {
    let Some(py) = pyenv::python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = dir.path().join("rec");
    let mut d = start_recording(dir.path(), &rec);
    let http = reqwest::blocking::Client::new();
    let base = d.base();
    put(
        &http,
        &base,
        "rec.a",
        json!({"integrator": "exp", "max_gap_s": 2.0}),
    );
    put(&http, &base, "rec-b", json!({}));
    let mut sent: std::collections::HashMap<&str, Vec<(u64, [f64; 3])>> = Default::default();
    // rec.a's batches come as JSON, rec-b's as protobuf.
    for b in 0..30u64 {
        for (k, id) in ["rec.a", "rec-b"].into_iter().enumerate() {
            let s = samples(b * 2 + k as u64, 1_000_000_000 + b * 2000 * 3_500_000, 2000);
            assert_eq!(post(&http, &base, id, &s, k == 1), 200);
            sent.entry(id).or_default().extend(s);
        }
        if b == 10 {
            // Rejected (t_ns not after the last one): never recorded.
            let s = samples(99, 5, 10);
            assert_eq!(post(&http, &base, "rec.a", &s, false), 409);
            assert_eq!(post(&http, &base, "rec-b", &s, true), 409);
        }
    }
    let finals: Vec<Value> = ["rec.a", "rec-b"]
        .iter()
        .map(|id| {
            http.get(format!("{base}/v1/streams/{id}/attitude"))
                .send()
                .expect("GET")
                .json()
                .expect("json")
        })
        .collect();
    let configs: Vec<Value> = ["rec.a", "rec-b"]
        .iter()
        .map(|id| {
            let d: Value = http
                .get(format!("{base}/v1/streams/{id}"))
                .send()
                .expect("GET")
                .json()
                .expect("json");
            d["config"].clone()
        })
        .collect();
    let metrics = http
        .get(format!("{base}/metrics"))
        .send()
        .expect("metrics")
        .text()
        .expect("text");
    assert!(
        metrics.contains("orientd_record_dropped_total 0"),
        "{metrics}"
    );
    assert!(d.sigterm().success());

    let got = read_dir(&py, &rec);
    let files = got["files"].as_array().expect("files");
    assert!(
        files.len() >= 2,
        "the size limit rotated the files: {files:?}"
    );
    for f in files {
        assert_eq!(f["complete"], true, "every file is whole: {f}");
        assert!(
            f["name"].as_str().unwrap().starts_with("orientd-20"),
            "named by start time: {f}"
        );
    }
    // Rotation at 1 MiB: every file but the last is about that size (the
    // chunk that crosses the limit is at most 1 MiB before compression).
    for f in &files[..files.len() - 1] {
        let size = f["size"].as_u64().unwrap();
        assert!(
            (1 << 20..(5 << 19)).contains(&size),
            "a rotated file's size: {f}"
        );
    }
    for (i, id) in ["rec.a", "rec-b"].iter().enumerate() {
        let s = &got["streams"][id];
        let want = &sent[id];
        assert_eq!(
            as_u64s(&s["t_ns"]),
            want.iter().map(|x| x.0).collect::<Vec<_>>(),
            "{id}: every accepted sample, in order, nothing else"
        );
        assert_eq!(
            as_f64s(&s["gyro"]),
            want.iter().flat_map(|x| x.1).collect::<Vec<_>>(),
            "{id}: the rates bit for bit"
        );
        // The configuration travels with the samples.
        assert_eq!(
            s["configs"].as_array().unwrap().len(),
            1,
            "{id}: one config"
        );
        let cfg: Value = serde_json::from_str(s["configs"][0].as_str().expect("config")).unwrap();
        assert_eq!(
            cfg, configs[i],
            "{id}: the configuration the daemon reports"
        );
        // The last attitude before the file closed is the final one.
        let last = s["attitudes"]
            .as_array()
            .unwrap()
            .last()
            .expect("attitudes")
            .clone();
        assert_eq!(last, finals[i], "{id}: the last recorded attitude");
        let tf = s["transforms"]
            .as_array()
            .unwrap()
            .last()
            .expect("transforms")
            .clone();
        assert_eq!(tf["parent"], "world");
        assert_eq!(tf["child"], *id);
        assert_eq!(tf["q"], finals[i]["quaternion"]);
    }
}

#[test]
fn after_kill_9_the_files_read_up_to_the_last_chunk() {
    let Some(py) = pyenv::python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = dir.path().join("rec");
    let mut d = start_recording(dir.path(), &rec);
    let http = reqwest::blocking::Client::new();
    let base = d.base();
    put(&http, &base, "crash", json!({}));
    let mut sent = Vec::new();
    for b in 0..40u64 {
        let s = samples(b, 1_000_000_000 + b * 2000 * 3_500_000, 2000);
        assert_eq!(post(&http, &base, "crash", &s, true), 200);
        sent.extend(s);
    }
    // Files open lazily: if the 40th batch filled a file, the writer closed
    // it and no file is open. One more (single-sample) batch opens the next
    // one, so the kill below meets an open file (unless this one sample
    // fills that file as well: about 1/2000 as likely as the case it covers;
    // without it the test failed once under load, rotation on the last batch).
    let s = samples(40, 1_000_000_000 + 40 * 2000 * 3_500_000, 1);
    assert_eq!(post(&http, &base, "crash", &s, false), 200);
    sent.extend(s);
    // The writer ends its chunk at least every second.
    std::thread::sleep(Duration::from_millis(2500));
    d.kill9();

    let got = read_dir(&py, &rec);
    let files = got["files"].as_array().expect("files");
    assert!(files.len() >= 2, "rotated: {files:?}");
    for f in &files[..files.len() - 1] {
        assert_eq!(f["complete"], true, "a rotated file is whole: {f}");
    }
    let last = files.last().unwrap();
    assert_eq!(
        last["complete"], false,
        "the open file has no footer: {last}"
    );
    assert!(last["messages"].as_u64().unwrap() > 0, "{last}");
    assert_eq!(
        as_u64s(&got["streams"]["crash"]["t_ns"]),
        sent.iter().map(|x| x.0).collect::<Vec<_>>(),
        "everything sent before the last flush is readable"
    );
}
