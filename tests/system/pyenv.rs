//! Python venvs made by the tests themselves under the target dir, all by
//! [`venv`] (one lock: one venv is made at a time): the MCAP reader and
//! writer (PyPI `mcap`, `mcap-ros2-support`, `protobuf`), the iceoryx2
//! binding, and the other pinned sets (schemathesis, Selenium for the
//! dashboard, the deploy validators). If pip cannot install them, the tests
//! that need them fail when `CI` is set and print SKIPPED otherwise.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// The pinned packages.
const PACKAGES: [&str; 3] = [
    "mcap==1.6.0",
    "mcap-ros2-support==0.6.0",
    "protobuf==7.37.0",
];

/// The venv's python, or `None` (outside CI) when it cannot be made.
pub fn python() -> Option<PathBuf> {
    venv(
        "pyenv-mcap-1.6.0",
        &PACKAGES,
        "import importlib.metadata as m, mcap, mcap_ros2, google.protobuf; \
         assert m.version('mcap') == '1.6.0' and m.version('mcap-ros2-support') == '0.6.0'",
    )
}

/// The iceoryx2 binding's venv (matching the daemon's crate exactly,
/// proto/shm.md), or `None` (outside CI) when it cannot be made.
pub fn iceoryx2() -> Option<PathBuf> {
    venv(
        "pyenv-iceoryx2-0.10.0",
        &["iceoryx2==0.10.0"],
        "import importlib.metadata as m, iceoryx2; assert m.version('iceoryx2') == '0.10.0'",
    )
}

/// The python of a venv `name` under the target dir holding `packages`
/// (pip-installed on first use; `probe`, a Python snippet, says whether they
/// are there), or `None` (outside CI) when it cannot be made.
pub fn venv(name: &str, packages: &[&str], probe: &str) -> Option<PathBuf> {
    // Tests run in parallel: one makes a venv, the others wait for it.
    static LOCK: Mutex<()> = Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let py = dir.join("bin/python");
    let ready = || {
        Command::new(&py)
            .args(["-c", probe])
            .status()
            .is_ok_and(|s| s.success())
    };
    if ready() {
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
            &format!("pip install {packages:?}"),
            Command::new(dir.join("bin/pip"))
                .args(["install", "--quiet"])
                .args(packages),
        )
    });
    match made {
        Ok(()) if ready() => Some(py),
        other => {
            let why = other
                .err()
                .unwrap_or_else(|| "the packages do not import".into());
            assert!(
                std::env::var_os("CI").is_none(),
                "CI is set and {packages:?} cannot be installed: {why}"
            );
            eprintln!("SKIPPED: cannot install {packages:?} ({why}); set CI to make this fail");
            None
        }
    }
}

/// Runs `script` with `args` in the venv and returns its stdout (panics,
/// with its stderr, when it fails).
pub fn run(py: &Path, script: &str, args: &[&str]) -> String {
    let out = Command::new(py)
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "python failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
