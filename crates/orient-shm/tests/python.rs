//! Cross-language test with the official iceoryx2 Python binding (PyPI
//! `iceoryx2==0.10.0`, matching the Rust crate): the example clients in
//! `clients/python/` publish a stream's gyro batches (some invalid) and
//! subscribe to its attitudes; the results and the attitudes received in
//! Python must equal what the engine holds and what a reference engine fed the
//! same accepted batches directly computes — bit for bit.
//!
//! The test builds its own venv under the target dir. If pip cannot install
//! the wheel, it fails when `CI` is set and prints SKIPPED otherwise.

mod common;

use common::{Daemon, Iox, TIMEOUT, body_config, expected_message, ramp};
use orient_engine::{Engine, EngineConfig, Sample, StreamId};
use serde_json::{Value, json};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const ICEORYX2: &str = "iceoryx2==0.10.0";

fn clients_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../clients/python")
}

/// A venv with the binding, or `None` (outside CI) when it cannot be made.
fn venv() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pyenv-iceoryx2-0.10.0");
    let py = dir.join("bin/python");
    let has_binding = || {
        Command::new(&py)
            .args([
                "-c",
                "import importlib.metadata as m, iceoryx2; assert m.version('iceoryx2') == '0.10.0'",
            ])
            .status()
            .is_ok_and(|s| s.success())
    };
    if has_binding() {
        return Some(py);
    }
    let step = |what: &str, cmd: &mut Command| -> Result<(), String> {
        match cmd.output() {
            Ok(o) if o.status.success() => Ok(()),
            Ok(o) => Err(format!("{what}: {}", String::from_utf8_lossy(&o.stderr))),
            Err(e) => Err(format!("{what}: {e}")),
        }
    };
    let made = step(
        "python3 -m venv",
        Command::new("python3").args(["-m", "venv"]).arg(&dir),
    )
    .and_then(|()| {
        step(
            &format!("pip install {ICEORYX2}"),
            Command::new(dir.join("bin/pip")).args(["install", "--quiet", ICEORYX2]),
        )
    });
    match made {
        Ok(()) if has_binding() => Some(py),
        other => {
            let why = other
                .err()
                .unwrap_or_else(|| "the binding does not import".into());
            assert!(
                std::env::var_os("CI").is_none(),
                "CI is set and the Python binding cannot be installed: {why}"
            );
            eprintln!("SKIPPED: cannot install {ICEORYX2} ({why}); set CI to make this fail");
            None
        }
    }
}

fn batch_json(samples: &[Sample]) -> Value {
    let num = |x: f64| {
        if x.is_finite() {
            json!(x)
        } else {
            // JSON has no NaN/inf: publish.py reads these strings with float().
            json!(x.to_string().to_lowercase())
        }
    };
    Value::Array(
        samples
            .iter()
            .map(|s| json!([s.t_ns, [num(s.gyro[0]), num(s.gyro[1]), num(s.gyro[2])]]))
            .collect(),
    )
}

fn f64s(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(f64s).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

#[test]
fn python_publisher_and_subscriber_agree_with_the_engine() {
    let Some(py) = venv() else { return };
    let iox = Iox::new("python");
    let d = Daemon::start(&iox);
    let id = "py-imu";
    let key = d.create(id, &body_config());

    // 20 good batches, with an out-of-order and a non-finite one in between.
    let mut batches: Vec<(Vec<Sample>, u32, Option<u64>)> = Vec::new();
    for b in 0..20u64 {
        batches.push((ramp(b * 50, 5, 10), 0, None));
        if b == 7 {
            batches.push((ramp(b * 50, 2, 10), 1, Some(0)));
        }
        if b == 13 {
            let mut bad = ramp(b * 50 + 45, 3, 1);
            bad[2].gyro[1] = f64::NAN;
            batches.push((bad, 2, Some(2)));
        }
    }
    let total: u64 = batches
        .iter()
        .filter(|(_, st, _)| *st == 0)
        .map(|(b, _, _)| b.len() as u64)
        .sum();
    let file = iox.dir.path().join("batches.json");
    let doc = Value::Array(batches.iter().map(|(b, _, _)| batch_json(b)).collect());
    std::fs::write(&file, doc.to_string()).unwrap();

    let run = |script: &str, args: &[String]| {
        Command::new(&py)
            .arg(clients_dir().join(script))
            .args(args)
            .envs(iox.env())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn python")
    };
    // Two subscribers: on the stream's own service and on the all-streams
    // one. The latter has no history, so it must be subscribed (it says so on
    // its first line) before the first batch goes out; the former opens its
    // service once it appears, with the stream's first update, and gets the
    // latest attitude as history.
    let subscribe = |extra: &[&str]| {
        let mut args: Vec<String> = vec![
            "--key".into(),
            key.to_string(),
            "--until-samples".into(),
            total.to_string(),
            "--timeout".into(),
            TIMEOUT.as_secs().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let mut child = run("subscribe.py", &args);
        let lines = BufReader::new(child.stdout.take().unwrap()).lines();
        (child, lines)
    };
    let subscribed = |lines: &mut std::io::Lines<BufReader<std::process::ChildStdout>>| {
        let first: Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
        assert_eq!(first, json!({ "subscribed": key }));
    };
    let mut all = subscribe(&["--all"]);
    subscribed(&mut all.1);
    let mut own = subscribe(&[]);
    let publisher = run(
        "publish.py",
        &[
            "--key".into(),
            key.to_string(),
            "--batches".into(),
            file.display().to_string(),
        ],
    );
    let out = publisher.wait_with_output().expect("publish.py");
    assert!(out.status.success(), "publish.py failed");
    let results: Vec<Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(results.len(), batches.len());
    for (i, (r, (b, status, index))) in results.iter().zip(&batches).enumerate() {
        assert_eq!(r["batch_seq"], json!(i + 1));
        assert_eq!(r["status"], json!(status), "batch {i}: {r}");
        assert_eq!(r["index"], json!(index), "batch {i}: {r}");
        let accepted = if *status == 0 { b.len() } else { 0 };
        assert_eq!(r["accepted"], json!(accepted), "batch {i}: {r}");
    }

    subscribed(&mut own.1);
    let subs = [own, all];
    let mut lasts = Vec::new();
    for (which, (mut child, lines)) in ["own service", "all-streams service"].iter().zip(subs) {
        let started = Instant::now();
        let mut attitudes = Vec::new();
        for line in lines {
            let v: Value = serde_json::from_str(&line.unwrap()).unwrap();
            if v.get("samples").is_some() {
                attitudes.push(v);
            }
            assert!(started.elapsed() < TIMEOUT);
        }
        assert!(
            child.wait().unwrap().success(),
            "subscribe.py on the {which} did not see the last update"
        );
        let samples: Vec<u64> = attitudes
            .iter()
            .map(|a| a["samples"].as_u64().unwrap())
            .collect();
        assert!(
            samples.windows(2).all(|w| w[0] < w[1]),
            "{which}: {samples:?}"
        );
        lasts.push(attitudes.pop().unwrap());
    }
    // Both services carried the same final message.
    assert_eq!(lasts[0], lasts[1]);
    let last = &lasts[0];

    // Equal to the engine's current state, field by field, bit for bit ...
    let want = expected_message(&d.engine, id);
    assert_eq!(last["shm_key"], json!(key));
    assert_eq!(last["t_ns"], json!(want.t_ns));
    assert_eq!(last["samples"], json!(total));
    assert_eq!(f64s(&last["quaternion"]), want.quaternion);
    assert_eq!(f64s(&last["matrix"]), want.matrix);
    assert_eq!(f64s(&last["angular_velocity"]), want.angular_velocity);
    assert_eq!(
        f64s(&last["angular_acceleration"]),
        want.angular_acceleration
    );
    let f = &last["forces_body"];
    assert_eq!(f64s(&f["centrifugal"]), want.centrifugal);
    assert_eq!(f64s(&f["coriolis"]), want.coriolis);
    assert_eq!(f64s(&f["euler"]), want.euler);
    assert_eq!(f64s(&f["total"]), want.total);
    // ... and to an engine fed the accepted batches directly (what HTTP answers).
    let reference = Engine::new(EngineConfig::default(), vec![]);
    reference
        .put(&StreamId::parse(id).unwrap(), &body_config())
        .unwrap();
    for (b, status, _) in &batches {
        if *status == 0 {
            reference.ingest(id, b).unwrap();
        }
    }
    assert_eq!(expected_message(&reference, id), want);
    // Rejections over shm were counted on the stream, per reason.
    let c = d.engine.view(id).unwrap().counters;
    let by: Vec<(&str, u64)> = c
        .rejected_by_reason()
        .map(|(r, n)| (r.as_str(), n))
        .filter(|(_, n)| *n > 0)
        .collect();
    assert_eq!(by, [("out_of_order", 2), ("non_finite", 3)]);
}
