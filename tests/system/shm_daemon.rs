//! The real binary's shared-memory side: `--shm-iox-root`/`--shm-iox-prefix`
//! reach iceoryx2 (the services appear there and nowhere else), samples
//! POSTed over HTTP come out on the all-streams attitudes service with the
//! numbers HTTP answers, /metrics has the adapter's totals, and the daemon
//! raised its open-file limit.

use crate::support::Orientd;
use iceoryx2::prelude::*;
use orient_testkit::shm::{ShmWorld, dev_shm_files};
use orient_wire::shm::{Attitude, ServiceNames};
use std::time::{Duration, Instant};

#[test]
fn http_updates_come_out_on_the_all_streams_service_of_the_configured_iceoryx2() {
    let env = ShmWorld::new("shm-daemon");
    let prefix = env.prefix.as_str();
    let mut args = vec!["--durability".to_string(), "none".into()];
    args.extend(env.args());
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut d = Orientd::start(&env.data_dir(), &args);
    let node = NodeBuilder::new()
        .config(&env.iox_config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let name = ServiceName::new(&ServiceNames::new(prefix).attitudes()).unwrap();
    let listener = node
        .service_builder(&name)
        .event()
        .open()
        .expect("the daemon created its services under the given root and prefix")
        .listener_builder()
        .create()
        .unwrap();
    let sub = node
        .service_builder(&name)
        .publish_subscribe::<Attitude>()
        .open()
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    // Under iceoryx2's default root and prefix the services do not exist.
    // (The default node creates that prefix's one /dev/shm segment and the
    // default root's directories if no other process has; the guards remove
    // them again then, not otherwise.)
    let _default_segment = NewShmFiles::since_now("iox2_");
    let _default_root = EmptyDirsIfNew::at("/tmp/iceoryx2", &["nodes", "services"]);
    let default_node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    assert!(
        default_node
            .service_builder(&name)
            .publish_subscribe::<Attitude>()
            .open()
            .is_err()
    );

    let http = reqwest::blocking::Client::new();
    let base = d.base();
    let desc: serde_json::Value = http
        .put(format!("{base}/v1/streams/imu"))
        .json(&serde_json::json!({}))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let key = desc["shm_key"].as_u64().unwrap();
    let samples: Vec<_> = (1..=20u64)
        .map(|k| serde_json::json!({"t_ns": k * 10_000_000, "gyro": [0.1, -0.2, 0.3 * k as f64]}))
        .collect();
    let r = http
        .post(format!("{base}/v1/streams/imu/samples"))
        .json(&serde_json::json!({ "samples": samples }))
        .send()
        .unwrap();
    assert_eq!(r.status(), 200);
    let start = Instant::now();
    let got = loop {
        let mut last = None;
        while let Some(a) = sub.receive().unwrap() {
            if a.shm_key == key {
                last = Some(*a);
            }
        }
        if let Some(a) = last.filter(|a| a.samples == 20) {
            break a;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no attitude arrived"
        );
        listener
            .timed_wait(|_| {}, Duration::from_millis(200))
            .unwrap();
    };
    let att: serde_json::Value = http
        .get(format!("{base}/v1/streams/imu/attitude"))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let q: Vec<f64> = serde_json::from_value(att["quaternion"].clone()).unwrap();
    let m: Vec<Vec<f64>> = serde_json::from_value(att["matrix"].clone()).unwrap();
    let w: Vec<f64> = serde_json::from_value(att["angular_velocity"].clone()).unwrap();
    assert_eq!(got.quaternion.to_vec(), q);
    assert_eq!(got.matrix.to_vec(), m.concat());
    assert_eq!(got.angular_velocity.to_vec(), w);
    assert_eq!(Some(got.t_ns), att["t_ns"].as_u64());
    assert_eq!(got.t_ns, 200_000_000);

    // /metrics exports the adapter's own totals (the stream's own service is
    // opened just after its first update went out on the all-streams one).
    let value = |metrics: &str, name: &str| -> f64 {
        metrics
            .lines()
            .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.parse().ok())
            .unwrap_or_else(|| panic!("{name} missing from /metrics:\n{metrics}"))
    };
    let start = Instant::now();
    let metrics = loop {
        let m = http
            .get(format!("{base}/metrics"))
            .send()
            .unwrap()
            .text()
            .unwrap();
        if value(&m, "orientd_shm_stream_services") == 1.0 {
            break m;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no stream service:\n{m}"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let value = |name: &str| value(&metrics, name);
    assert!(value("orientd_shm_attitudes_multiplexed_total") >= 1.0);
    assert!(value("orientd_shm_attitudes_published_total") >= 1.0);
    assert!(value("orientd_shm_stream_services_limit") >= 1.0);
    assert_eq!(value("orientd_shm_attitude_errors_total"), 0.0);

    // The soft open-file limit was raised to the hard one.
    let limits = std::fs::read_to_string(format!("/proc/{}/limits", d.child.id())).unwrap();
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max open files"))
        .unwrap();
    let f: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(f[3], f[4], "soft != hard: {line}");
    assert!(d.sigterm().success());
    drop(node);
    drop(default_node);
}

/// Removes, when dropped, the `/dev/shm` files with a prefix that did not
/// exist when it was made (so a test leaves nothing behind, and never
/// removes another process's file that was there before).
struct NewShmFiles {
    prefix: &'static str,
    before: Vec<std::path::PathBuf>,
}

impl NewShmFiles {
    fn since_now(prefix: &'static str) -> Self {
        Self {
            prefix,
            before: dev_shm_files(prefix),
        }
    }
}

impl Drop for NewShmFiles {
    fn drop(&mut self) {
        for f in dev_shm_files(self.prefix) {
            if !self.before.contains(&f) {
                let _ = std::fs::remove_file(f);
            }
        }
    }
}

/// Removes, when dropped, a directory and the named subdirectories that did
/// not exist when it was made, as far as they are empty (`remove_dir` never
/// removes anything another process put there).
struct EmptyDirsIfNew {
    root: Option<std::path::PathBuf>,
    subdirs: &'static [&'static str],
}

impl EmptyDirsIfNew {
    fn at(root: &str, subdirs: &'static [&'static str]) -> Self {
        let root = std::path::PathBuf::from(root);
        Self {
            root: (!root.exists()).then_some(root),
            subdirs,
        }
    }
}

impl Drop for EmptyDirsIfNew {
    fn drop(&mut self) {
        if let Some(root) = &self.root {
            for d in self.subdirs {
                let _ = std::fs::remove_dir(root.join(d));
            }
            let _ = std::fs::remove_dir(root);
        }
    }
}
