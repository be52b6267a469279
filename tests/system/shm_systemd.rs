//! The systemd drop-in for local shared-memory clients (issue #14, item 11),
//! `deploy/systemd/orientd.service.d/shm-clients.conf`, with its user
//! (`orientd.sysusers.conf`): `systemd-analyze verify` accepts the unit with
//! it and its offline exposure stays within the unit's bound; and, since
//! systemd cannot run in the test container, a mount namespace reproduces
//! what the unit gives the daemon — its own `/tmp`, `/run/orientd` shared with
//! the host with the drop-in's mode, the unit's umask, a non-root user, the
//! drop-in's `--shm-iox-root` — and shows a client of the unit's user reaching
//! the daemon both ways, a client of another user shut out, and every file
//! iceoryx2 made owner-only. The control: with iceoryx2's root in the private
//! `/tmp` (the base unit's layout) the same client finds nothing. Needs root
//! (mount namespaces, a second uid), as the disk-fault tests do.

use crate::support::{self, Orientd, bin, is_root};
use orient_testkit::shm::{ShmWorld, dev_shm_files};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Stand-ins for the unit's user `orientd` and for anyone else.
const UNIT_UID: u32 = 64_901;
const OTHER_UID: u32 = 64_902;

fn deploy(rel: &str) -> String {
    let p = support::root().join("deploy").join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `key -> values` of a unit file's `[Service]` section (repeats accumulate;
/// an empty assignment, which resets a list, clears the values before it).
fn service_keys(text: &str) -> BTreeMap<String, Vec<String>> {
    let mut out: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut in_service = false;
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if line.starts_with('[') {
            in_service = line == "[Service]";
            continue;
        }
        let (k, v) = line.split_once('=').expect("key=value");
        if in_service {
            let values = out.entry(k.to_string()).or_default();
            if v.is_empty() {
                values.clear();
            } else {
                values.push(v.to_string());
            }
        }
    }
    out
}

fn one<'a>(keys: &'a BTreeMap<String, Vec<String>>, k: &str) -> &'a str {
    keys.get(k)
        .and_then(|v| v.last())
        .unwrap_or_else(|| panic!("[Service] lacks {k}="))
}

/// The drop-in's settings, checked against the base unit: the same command
/// with iceoryx2's root under the runtime directory. Returns that root and
/// the runtime directory's mode.
fn drop_in() -> (String, u32) {
    let base = service_keys(&deploy("systemd/orientd.service"));
    let conf = service_keys(&deploy("systemd/orientd.service.d/shm-clients.conf"));
    assert_eq!(one(&conf, "DynamicUser"), "no");
    assert_eq!(one(&conf, "User"), "orientd");
    assert_eq!(one(&conf, "RemoveIPC"), "no");
    // The hardening of the base unit is not switched off by the drop-in.
    for k in [
        "PrivateTmp",
        "PrivateDevices",
        "ProtectSystem",
        "PrivateUsers",
    ] {
        assert!(!conf.contains_key(k), "the drop-in changes {k}=");
        assert_ne!(one(&base, k), "no", "{k}");
    }
    let exec = conf.get("ExecStart").expect("ExecStart");
    assert_eq!(exec.len(), 1, "the drop-in resets ExecStart, then sets one");
    let root_flag = " --shm-iox-root ";
    let (cmd, root) = exec[0].split_once(root_flag).expect("--shm-iox-root");
    assert_eq!(cmd, one(&base, "ExecStart"), "the base unit's command");
    let run = format!("/run/{}/", one(&conf, "RuntimeDirectory"));
    assert!(root.starts_with(&run), "{root} is not under {run}");
    let mode = u32::from_str_radix(one(&conf, "RuntimeDirectoryMode"), 8).expect("octal mode");
    (root.to_string(), mode)
}

/// `systemd-analyze`, installed as the deploy test does; its absence fails.
fn systemd_analyze() -> PathBuf {
    support::which("systemd-analyze")
        .or_else(|| {
            if support::may_install() {
                support::apt_install(&[&["systemd"]]);
            }
            support::which("systemd-analyze")
        })
        .expect("systemd-analyze is needed (Debian package `systemd`)")
}

/// The unit and the drop-in in `dir` as systemd would load them, with the
/// binary under test as ExecStart (verify wants an executable).
fn install_unit(dir: &Path, extra: &str) -> PathBuf {
    let orientd = bin("orientd");
    let exe = orientd.to_str().unwrap();
    let unit = dir.join("orientd.service");
    std::fs::write(
        &unit,
        deploy("systemd/orientd.service").replace("/usr/local/bin/orientd", exe),
    )
    .unwrap();
    let d = dir.join("orientd.service.d");
    std::fs::create_dir_all(&d).unwrap();
    let conf = deploy("systemd/orientd.service.d/shm-clients.conf");
    std::fs::write(
        d.join("shm-clients.conf"),
        conf.replace("/usr/local/bin/orientd", exe) + extra,
    )
    .unwrap();
    unit
}

#[test]
fn the_shm_drop_in_verifies_and_keeps_the_units_exposure() {
    drop_in();
    let analyze = systemd_analyze();
    let dir = tempfile::tempdir().unwrap();
    let verify = |extra: &str| {
        let unit = install_unit(dir.path(), extra);
        let out = Command::new(&analyze)
            .arg("verify")
            .arg(&unit)
            .output()
            .expect("systemd-analyze verify");
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (ok, stderr) = verify("");
    assert!(ok, "systemd-analyze verify:\n{stderr}");
    assert!(
        !stderr.contains("orientd.service"),
        "systemd-analyze verify warns:\n{stderr}"
    );
    // The drop-in is read: a key systemd does not know in it is reported.
    let (_, stderr) = verify("NoSuchKeyForTheTest=1\n");
    assert!(
        stderr.contains("NoSuchKeyForTheTest"),
        "verify did not read the drop-in:\n{stderr}"
    );
    // Offline exposure (0-10, x10 as the threshold): within the base unit's 2.0.
    let unit = install_unit(dir.path(), "");
    let out = Command::new(&analyze)
        .args(["security", "--offline=yes", "--threshold=20", "--no-pager"])
        .arg(&unit)
        .output()
        .expect("systemd-analyze security");
    let report = String::from_utf8_lossy(&out.stdout);
    let overall = report
        .lines()
        .find(|l| l.contains("Overall exposure level"))
        .unwrap_or("(no overall line)");
    eprintln!("systemd-analyze security --offline, unit + shm drop-in: {overall}");
    assert!(out.status.success(), "systemd-analyze security:\n{report}");
    // The report is of the unit with the drop-in: its static user, its RemoveIPC=no.
    let line = |key: &str| {
        report
            .lines()
            .find(|l| l.contains(key))
            .unwrap_or_else(|| panic!("no {key} in the report:\n{report}"))
    };
    assert!(
        line("User=/DynamicUser=").contains("static non-root user"),
        "{report}"
    );
    assert!(line("RemoveIPC=").starts_with('✗'), "{report}");
}

#[test]
fn the_sysusers_entry_creates_the_drop_ins_user() {
    let sysusers = support::which("systemd-sysusers").expect("systemd-sysusers (package systemd)");
    let root = tempfile::tempdir().unwrap();
    std::fs::create_dir(root.path().join("etc")).unwrap();
    let out = Command::new(sysusers)
        .arg(format!("--root={}", root.path().display()))
        .arg(support::root().join("deploy/systemd/orientd.sysusers.conf"))
        .output()
        .expect("systemd-sysusers");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let passwd = std::fs::read_to_string(root.path().join("etc/passwd")).unwrap();
    let group = std::fs::read_to_string(root.path().join("etc/group")).unwrap();
    let user: Vec<&str> = passwd
        .lines()
        .find(|l| l.starts_with("orientd:"))
        .unwrap_or_else(|| panic!("no user orientd:\n{passwd}"))
        .split(':')
        .collect();
    assert_eq!(user[5], "/var/lib/orientd", "home = the state directory");
    let gid = user[3];
    assert!(
        group
            .lines()
            .any(|l| l.starts_with("orientd:") && l.split(':').nth(2) == Some(gid)),
        "group orientd is the user's own:\n{group}"
    );
}

/// A test's stand-in for the host side of what the unit sees: the runtime
/// directory (bind-mounted at `/run/orientd` in the namespaces) and the
/// state directory, outside `/tmp` (a private `/tmp` hides the host's).
struct Unit {
    env: ShmWorld,
    dir: tempfile::TempDir,
    run: PathBuf,
    data: PathBuf,
}

impl Unit {
    fn new(tag: &str, run_mode: u32) -> Self {
        assert!(
            is_root(),
            "the shm systemd tests make mount namespaces and a second user: they need root (as in CI)"
        );
        let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
        let run = dir.path().join("run-orientd");
        let data = dir.path().join("state");
        for (d, mode) in [(&run, run_mode), (&data, 0o700)] {
            std::fs::create_dir(d).unwrap();
            std::os::unix::fs::chown(d, Some(UNIT_UID), Some(UNIT_UID)).unwrap();
            std::fs::set_permissions(d, std::fs::Permissions::from_mode(mode)).unwrap();
        }
        Self {
            env: ShmWorld::new(tag),
            dir,
            run,
            data,
        }
    }

    /// `cmd` as `uid`, in a mount namespace with this unit's runtime
    /// directory at `/run/orientd`, the unit's umask, and (`private_tmp`) a
    /// `/tmp` of its own.
    fn command(&self, uid: u32, private_tmp: bool, cmd: &[&str]) -> Command {
        let script = r#"set -e
run="$1"; id="$2"; tmp="$3"; shift 3
mount -t tmpfs -o mode=0755 tmpfs /run
mkdir /run/orientd
mount --bind "$run" /run/orientd
if [ "$tmp" = private ]; then mount -t tmpfs -o mode=1777 tmpfs /tmp; fi
umask 0077
exec setpriv --reuid="$id" --regid="$id" --clear-groups --no-new-privs -- "$@""#;
        let mut c = Command::new("unshare");
        c.args([
            "--mount",
            "--propagation",
            "private",
            "--",
            "sh",
            "-c",
            script,
            "sh",
        ])
        .arg(&self.run)
        .arg(uid.to_string())
        .arg(if private_tmp { "private" } else { "host" })
        .args(cmd);
        c
    }

    /// orientd as the unit runs it, its iceoryx2 root at `iox_root` (a path
    /// inside the namespace).
    fn start_daemon(&self, iox_root: &str) -> Orientd {
        let data = self.data.to_str().unwrap();
        let orientd = bin("orientd");
        let mut args = vec![
            orientd.to_str().unwrap(),
            "--listen",
            "127.0.0.1:0",
            "--log",
            "warn",
            "--data-dir",
            data,
            "--shm-prefix",
            &self.env.prefix,
            "--shm-iox-prefix",
            &self.env.iox_prefix,
        ];
        args.extend(["--shm-iox-root", iox_root]);
        let log = std::fs::File::create(self.dir.path().join("orientd.log")).unwrap();
        let mut child = self
            .command(UNIT_UID, true, &args)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .expect("spawn orientd in its namespace");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let Some(addr) = line.strip_prefix("listening on http://") else {
            let _ = child.kill();
            let _ = child.wait();
            panic!("orientd did not start: {line:?}; log: {}", self.log());
        };
        let addr = addr.trim().to_string();
        Orientd { child, addr }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(self.dir.path().join("orientd.log")).unwrap_or_default()
    }

    /// `orient-shm-tool ARGS` as `uid` (outside the daemon's `/tmp`) with
    /// iceoryx2's root at `iox_root`.
    fn client(&self, uid: u32, iox_root: &str, args: &[&str]) -> Output {
        let tool = bin("orient-shm-tool");
        let mut cmd = vec![tool.to_str().unwrap()];
        cmd.extend(args);
        self.command(uid, false, &cmd)
            .env("ORIENTD_SHM_PREFIX", &self.env.prefix)
            .env("IOX2_ROOT", format!("{}/", iox_root.trim_end_matches('/')))
            .env("IOX2_PREFIX", &self.env.iox_prefix)
            .output()
            .expect("run orient-shm-tool")
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Creates stream `id` and returns its shm key.
fn create(d: &Orientd, id: &str) -> u64 {
    let r = reqwest::blocking::Client::new()
        .put(format!("{}/v1/streams/{id}", d.base()))
        .json(&serde_json::json!({}))
        .send()
        .expect("PUT");
    assert_eq!(r.status(), 201);
    let v: serde_json::Value = r.json().unwrap();
    v["shm_key"].as_u64().expect("shm_key")
}

fn samples(d: &Orientd, id: &str) -> u64 {
    let v: serde_json::Value =
        reqwest::blocking::get(format!("{}/v1/streams/{id}/attitude", d.base()))
            .and_then(|r| r.json())
            .expect("GET attitude");
    v["samples"].as_u64().expect("samples")
}

/// Files (not directories) under `dir` and this unit's `/dev/shm` segments
/// whose mode lets anyone but their owner in, or whose owner is not the
/// unit's user, except iceoryx2's global management segment (world
/// read-write by its design, a 16-byte counter); and how many were looked at.
fn open_to_others(unit: &Unit, dir: &Path) -> (Vec<String>, usize, usize) {
    let mut bad = Vec::new();
    let check = |bad: &mut Vec<String>, p: &Path, md: &std::fs::Metadata| {
        if md.mode() & 0o077 != 0 || md.uid() != UNIT_UID {
            bad.push(format!(
                "{} {:o} uid {}",
                p.display(),
                md.mode() & 0o7777,
                md.uid()
            ));
        }
    };
    let mut files = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let md = e.path().symlink_metadata().unwrap();
            if md.is_dir() {
                if md.mode() & 0o022 != 0 {
                    bad.push(format!("{} writable by others", e.path().display()));
                }
                stack.push(e.path());
            } else {
                files += 1;
                check(&mut bad, &e.path(), &md);
            }
        }
    }
    let mut segments = 0;
    for f in dev_shm_files(&unit.env.iox_prefix) {
        if !f.to_string_lossy().ends_with(".global_mgmt") {
            segments += 1;
            check(&mut bad, &f, &std::fs::symlink_metadata(&f).unwrap());
        }
    }
    (bad, files, segments)
}

#[test]
fn a_client_of_the_units_user_reaches_the_daemon_and_no_one_else_does() {
    let (iox_root, run_mode) = drop_in();
    let unit = Unit::new("systemd", run_mode);
    let mut d = unit.start_daemon(&iox_root);
    let key = create(&d, "robot").to_string();
    let publish = [
        "publish",
        "--key",
        &key,
        "--count",
        "40",
        "--batch",
        "4",
        "--period-ms",
        "1",
        "--wait-ms",
        "10000",
    ];
    let out = unit.client(UNIT_UID, &iox_root, &publish);
    assert!(
        out.status.success(),
        "publisher of the unit's user: {}\n{}",
        text(&out.stderr),
        unit.log()
    );
    assert!(
        text(&out.stdout).contains("done 10 status=0"),
        "{}",
        text(&out.stdout)
    );
    assert_eq!(
        samples(&d, "robot"),
        40,
        "the daemon applied the client's batches"
    );
    let subscribe = [
        "subscribe",
        "--key",
        &key,
        "--count",
        "1",
        "--wait-ms",
        "10000",
    ];
    let out = unit.client(UNIT_UID, &iox_root, &subscribe);
    assert!(out.status.success(), "subscriber: {}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("\"samples\":40"),
        "the subscriber got the latest attitude: {}",
        text(&out.stdout)
    );
    // Anyone else: neither publishes nor subscribes.
    for args in [&publish[..], &subscribe[..]] {
        let out = unit.client(OTHER_UID, &iox_root, args);
        assert!(
            !out.status.success(),
            "{} as another user succeeded: {}",
            args[0],
            text(&out.stdout)
        );
        eprintln!("{} as another user: {}", args[0], text(&out.stderr).trim());
    }
    assert_eq!(
        samples(&d, "robot"),
        40,
        "nothing of the other user's arrived"
    );
    let (bad, files, segments) = open_to_others(&unit, &unit.run);
    assert!(
        files >= 10 && segments >= 3,
        "{files} files, {segments} segments looked at"
    );
    assert!(bad.is_empty(), "open to others: {bad:#?}");
    assert!(d.sigterm().success(), "orientd's exit; log: {}", unit.log());
}

#[test]
fn with_iceoryx2_in_the_units_private_tmp_a_client_finds_nothing() {
    // The base unit's layout (iceoryx2's default root is /tmp/iceoryx2/): the
    // same client, of the same user, cannot see the daemon's services.
    let unit = Unit::new("systemd-tmp", 0o700);
    let iox_root = format!("/tmp/orientd-systemd-test-{}", std::process::id());
    let mut d = unit.start_daemon(&iox_root);
    let key = create(&d, "robot").to_string();
    let out = unit.client(
        UNIT_UID,
        &iox_root,
        &[
            "publish",
            "--key",
            &key,
            "--count",
            "4",
            "--batch",
            "4",
            "--wait-ms",
            "2000",
        ],
    );
    // The client made its own root on the host's /tmp: remove it.
    let _ = std::fs::remove_dir_all(&iox_root);
    assert!(
        !out.status.success(),
        "the client reached a daemon behind PrivateTmp"
    );
    assert!(
        text(&out.stderr).contains("could not open"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(samples(&d, "robot"), 0);
    assert!(d.sigterm().success(), "orientd's exit; log: {}", unit.log());
}
