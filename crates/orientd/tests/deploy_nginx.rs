//! Scale-out by stream id, end to end: real nginx (Debian package) configured
//! from `deploy/nginx/orientd-sharded.conf.template` in front of 3 real
//! `orientd` processes on loopback. 300 streams are created, fed and read back
//! through nginx; each must live on exactly one instance; stopping one instance
//! must affect only its own streams.
//!
//! nginx is required: if it is not on the machine, the test installs the
//! `nginx-light` package itself when it runs as root with `CI` set (or with
//! `ORIENTD_TEST_INSTALL=1`), and fails with a clear message otherwise.

use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const STREAMS: usize = 300;
const INSTANCES: usize = 3;
/// Samples per stream, 10 ms apart: 0.1 s of constant rotation about z.
const SAMPLES: u64 = 11;
const DT_NS: u64 = 10_000_000;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[path = "../../../tests/system/support.rs"]
mod support;

/// A real `orientd` child process (memory only, no shared memory).
struct Daemon {
    proc: support::Orientd,
    base: String,
}

impl Daemon {
    fn start(data_dir: &Path) -> Daemon {
        let proc = support::Orientd::start(data_dir, &["--durability", "none", "--no-shm"]);
        Daemon {
            base: proc.addr.clone(),
            proc,
        }
    }

    /// SIGTERM and wait for a clean exit.
    fn stop(&mut self) {
        let s = self.proc.sigterm();
        assert!(s.success(), "orientd exited with {s}");
    }
}

/// nginx as a non-daemon child with everything (pid, logs, temp files) in `prefix`.
struct Nginx {
    child: Child,
    prefix: PathBuf,
}

impl Drop for Nginx {
    fn drop(&mut self) {
        // SIGQUIT would be graceful; the master's children die with it either way.
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin".into(), "/usr/local/sbin".into(), "/sbin".into()])
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// Finds nginx, installing Debian's `nginx-light` when that is allowed.
fn ensure_nginx() -> PathBuf {
    if let Some(p) = which("nginx") {
        return p;
    }
    let allowed = std::env::var_os("CI").is_some_and(|v| !v.is_empty() && v != "false")
        || std::env::var_os("ORIENTD_TEST_INSTALL").is_some_and(|v| v == "1");
    assert!(
        allowed && is_root(),
        "nginx is not installed and this test may not install it (needs root and CI=true or \
         ORIENTD_TEST_INSTALL=1): run `apt-get install -y nginx-light` and re-run"
    );
    let install = |pkg: &str| {
        Command::new("apt-get")
            .args([
                "-o",
                "DPkg::Lock::Timeout=300",
                "install",
                "-y",
                "--no-install-recommends",
            ])
            .arg(pkg)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status()
            .is_ok_and(|s| s.success())
    };
    if !install("nginx-light") && !install("nginx") {
        // The package lists may be missing or stale on a fresh machine.
        let _ = Command::new("apt-get")
            .args(["-o", "DPkg::Lock::Timeout=300", "update"])
            .status();
        let _ = install("nginx-light") || install("nginx");
    }
    which("nginx").unwrap_or_else(|| {
        panic!("nginx is still not installed after `apt-get install nginx-light` / `nginx`; see the apt output above")
    })
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .expect("bind port 0")
        .local_addr()
        .expect("addr")
        .port()
}

/// Renders the deploy template exactly as its header tells operators to.
fn render_template(listen: &str, upstreams: &[String]) -> String {
    let template =
        std::fs::read_to_string(repo_root().join("deploy/nginx/orientd-sharded.conf.template"))
            .expect("read the nginx template");
    assert_eq!(upstreams.len(), 3, "the template names three upstreams");
    let mut out = template.replace("${ORIENTD_LISTEN}", listen);
    for (k, u) in upstreams.iter().enumerate() {
        out = out.replace(&format!("${{ORIENTD_{k}}}"), u);
    }
    assert!(
        !out.contains("${"),
        "unsubstituted placeholder left in the template"
    );
    out
}

fn start_nginx(nginx: &Path, prefix: &Path, upstreams: &[String]) -> (Nginx, String) {
    // Workers may run as an unprivileged user: let them reach their temp dirs.
    let _ = Command::new("chmod").arg("755").arg(prefix).status();
    for d in ["logs", "conf", "temp"] {
        std::fs::create_dir_all(prefix.join(d)).expect("nginx dirs");
    }
    let mut last_err = String::new();
    // The free port is released before nginx binds it; retry if another process won the race.
    for _ in 0..5 {
        let port = free_port();
        let listen = format!("127.0.0.1:{port}");
        std::fs::write(
            prefix.join("conf/orientd.conf"),
            render_template(&listen, upstreams),
        )
        .expect("write snippet");
        let main_conf = format!(
            "# generated by crates/orientd/tests/deploy_nginx.rs\n\
             pid {p}/nginx.pid;\n\
             error_log {p}/logs/error.log warn;\n\
             worker_processes 1;\n\
             events {{ worker_connections 1024; }}\n\
             http {{\n\
               access_log off;\n\
               client_body_temp_path {p}/temp/body;\n\
               proxy_temp_path {p}/temp/proxy;\n\
               fastcgi_temp_path {p}/temp/fastcgi;\n\
               uwsgi_temp_path {p}/temp/uwsgi;\n\
               scgi_temp_path {p}/temp/scgi;\n\
               include {p}/conf/orientd.conf;\n\
             }}\n",
            p = prefix.display()
        );
        let conf = prefix.join("conf/nginx.conf");
        std::fs::write(&conf, main_conf).expect("write nginx.conf");
        let test = Command::new(nginx)
            .arg("-t")
            .arg("-c")
            .arg(&conf)
            .arg("-p")
            .arg(prefix)
            .arg("-e")
            .arg(prefix.join("logs/error.log"))
            .output()
            .expect("nginx -t");
        assert!(
            test.status.success(),
            "nginx rejects the rendered template: {}",
            String::from_utf8_lossy(&test.stderr)
        );
        let child = Command::new(nginx)
            .arg("-c")
            .arg(&conf)
            .arg("-p")
            .arg(prefix)
            .arg("-e")
            .arg(prefix.join("logs/error.log"))
            .args(["-g", "daemon off;"])
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn nginx");
        let mut ng = Nginx {
            child,
            prefix: prefix.to_path_buf(),
        };
        let client = http();
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if let Ok(Some(s)) = ng.child.try_wait() {
                last_err = format!(
                    "nginx exited with {s}: {}",
                    std::fs::read_to_string(ng.prefix.join("logs/error.log")).unwrap_or_default()
                );
                break;
            }
            if client
                .get(format!("http://{listen}/healthz"))
                .send()
                .is_ok_and(|r| r.status() == 200)
            {
                return (ng, format!("http://{listen}"));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        drop(ng);
    }
    panic!("nginx did not come up: {last_err}");
}

fn http() -> reqwest::blocking::Client {
    reqwest::blocking::Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .expect("client")
}

fn stream_id(i: usize) -> String {
    format!("robot-{i:03}.imu")
}

/// Rate about z for stream `i`, rad/s: distinct per stream so a mix-up shows.
fn rate(i: usize) -> f64 {
    0.01 * (i as f64 + 1.0)
}

fn expected_quaternion(i: usize) -> [f64; 4] {
    // Constant rate: the first sample only starts the clock, then SAMPLES-1 steps.
    let angle = rate(i) * (SAMPLES - 1) as f64 * DT_NS as f64 * 1e-9;
    [0.0, 0.0, (angle / 2.0).sin(), (angle / 2.0).cos()]
}

fn samples_body(i: usize, first: u64, n: u64) -> Value {
    json!({"samples": (first..first + n)
        .map(|k| json!({"t_ns": 1_000_000 + k * DT_NS, "gyro": [0.0, 0.0, rate(i)]}))
        .collect::<Vec<_>>()})
}

fn quaternion(v: &Value) -> [f64; 4] {
    let q = v["quaternion"].as_array().expect("quaternion array");
    std::array::from_fn(|k| q[k].as_f64().expect("number"))
}

fn assert_close(a: [f64; 4], b: [f64; 4], what: &str) {
    for k in 0..4 {
        assert!((a[k] - b[k]).abs() < 1e-9, "{what}: {a:?} vs {b:?}");
    }
}

#[test]
fn nginx_consistent_hash_shards_streams_across_three_instances() {
    let nginx = ensure_nginx();
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut daemons: Vec<Daemon> = (0..INSTANCES)
        .map(|k| Daemon::start(&tmp.path().join(format!("data{k}"))))
        .collect();
    let upstreams: Vec<String> = daemons.iter().map(|d| d.base.clone()).collect();
    let prefix = tmp.path().join("nginx");
    std::fs::create_dir_all(&prefix).expect("prefix");
    let (_nginx, lb) = start_nginx(&nginx, &prefix, &upstreams);
    let client = http();

    // Create and feed every stream through the load balancer.
    for i in 0..STREAMS {
        let id = stream_id(i);
        let r = client
            .put(format!("{lb}/v1/streams/{id}"))
            .json(&json!({"integrator": "exp", "history_s": 5.0}))
            .send()
            .expect("PUT through nginx");
        assert_eq!(r.status(), 201, "PUT {id}");
        let upstream = r
            .headers()
            .get("x-orientd-upstream")
            .and_then(|v| v.to_str().ok())
            .map(str::to_owned);
        assert!(
            upstream
                .as_deref()
                .is_some_and(|u| upstreams.iter().any(|x| x == u)),
            "PUT {id} answered by {upstream:?}"
        );
        // Two batches, so that the second must reach the same instance as the first.
        for (first, n) in [(0, 5), (5, SAMPLES - 5)] {
            let r = client
                .post(format!("{lb}/v1/streams/{id}/samples"))
                .json(&samples_body(i, first, n))
                .send()
                .expect("POST through nginx");
            assert_eq!(r.status(), 200, "POST {id}: {:?}", r.text());
        }
    }

    // Every attitude reads back through nginx, exactly.
    let mut through_lb = Vec::new();
    for i in 0..STREAMS {
        let id = stream_id(i);
        let r = client
            .get(format!("{lb}/v1/streams/{id}/attitude"))
            .send()
            .expect("GET through nginx");
        assert_eq!(r.status(), 200, "GET {id}");
        let v: Value = r.json().expect("attitude json");
        assert_eq!(v["samples"], SAMPLES, "{id}");
        let q = quaternion(&v);
        assert_close(q, expected_quaternion(i), &id);
        through_lb.push(q);
    }

    // Each stream lives on exactly one instance (asked directly), and the
    // instances share the load.
    let mut owner = Vec::new();
    let mut per_instance = BTreeMap::new();
    for (i, q_lb) in through_lb.iter().enumerate() {
        let id = stream_id(i);
        let holders: Vec<usize> = daemons
            .iter()
            .enumerate()
            .filter(|(_, d)| {
                let r = client
                    .get(format!("http://{}/v1/streams/{id}/attitude", d.base))
                    .send()
                    .expect("GET direct");
                match r.status().as_u16() {
                    200 => {
                        let v: Value = r.json().expect("json");
                        assert_close(quaternion(&v), *q_lb, &id);
                        true
                    }
                    404 => false,
                    s => panic!("GET {id} direct: {s}"),
                }
            })
            .map(|(k, _)| k)
            .collect();
        assert_eq!(holders.len(), 1, "{id} lives on {holders:?}");
        owner.push(holders[0]);
        *per_instance.entry(holders[0]).or_insert(0usize) += 1;
    }
    for k in 0..INSTANCES {
        let n = per_instance.get(&k).copied().unwrap_or(0);
        assert!(
            n >= STREAMS / 10,
            "instance {k} holds only {n} of {STREAMS} streams: {per_instance:?}"
        );
    }

    // Requests that span streams are refused with the reason, not misrouted.
    let r = client
        .post(format!("{lb}/v1/samples"))
        .json(&json!({"batches": []}))
        .send()
        .expect("POST /v1/samples");
    assert_eq!(r.status(), 421);
    assert_eq!(
        r.headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok()),
        Some("application/problem+json")
    );
    let problem: Value = r.json().expect("problem json");
    assert_eq!(problem["status"], 421);
    assert!(
        problem["detail"]
            .as_str()
            .is_some_and(|d| d.contains("/v1/streams/{id}/samples"))
    );

    // Stop one instance: only its streams are affected.
    let victim = 1;
    daemons[victim].stop();
    let mut affected = 0;
    for i in 0..STREAMS {
        let id = stream_id(i);
        let r = client
            .get(format!("{lb}/v1/streams/{id}/attitude"))
            .send()
            .expect("GET after stop");
        if owner[i] == victim {
            affected += 1;
            assert_eq!(r.status(), 502, "{id} was on the stopped instance");
            // Nor does a write move it elsewhere: no second, empty copy appears.
            let w = client
                .post(format!("{lb}/v1/streams/{id}/samples"))
                .json(&samples_body(i, SAMPLES, 1))
                .send()
                .expect("POST after stop");
            assert_eq!(w.status(), 502, "{id}");
        } else {
            assert_eq!(r.status(), 200, "{id} is on a running instance");
            let v: Value = r.json().expect("json");
            assert_eq!(v["samples"], SAMPLES, "{id}");
            assert_close(quaternion(&v), through_lb[i], &id);
            let w = client
                .post(format!("{lb}/v1/streams/{id}/samples"))
                .json(&samples_body(i, SAMPLES, 1))
                .send()
                .expect("POST after stop");
            assert_eq!(w.status(), 200, "{id}: {:?}", w.text());
        }
    }
    assert_eq!(affected, per_instance[&victim]);
    // The survivors hold exactly the streams they held before, no more.
    for (k, d) in daemons.iter().enumerate() {
        if k == victim {
            continue;
        }
        for (i, &o) in owner.iter().enumerate() {
            let status = client
                .get(format!("http://{}/v1/streams/{}", d.base, stream_id(i)))
                .send()
                .expect("GET direct")
                .status()
                .as_u16();
            assert_eq!(status, if o == k { 200 } else { 404 }, "{}", stream_id(i));
        }
    }
}
