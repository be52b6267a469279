//! The dashboard test's browser: Debian's Chromium with its chromedriver
//! (installed when allowed), Selenium and Pillow in a venv under the target
//! dir, and one headless session driven through `tests/system/browser.py`.

use crate::support;
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

const SELENIUM: &str = "selenium==4.38.0";
const PILLOW: &str = "pillow==11.3.0";
/// How long a wait in the browser may take before the test fails (a liveness
/// bound for a loaded machine, not a speed requirement).
const PATIENCE_S: f64 = 60.0;

/// Chromium and its driver, installing Debian's packages when allowed.
fn ensure_chromium() -> (PathBuf, PathBuf) {
    let found = || Some((support::which("chromium")?, support::which("chromedriver")?));
    if let Some(f) = found() {
        return f;
    }
    assert!(
        support::may_install(),
        "chromium is not installed and this test may not install it (needs root and CI=true \
         or ORIENTD_TEST_INSTALL=1): run `apt-get install -y chromium chromium-driver` and re-run"
    );
    assert!(
        support::apt_install(&[&["chromium", "chromium-driver"]]),
        "apt-get install chromium chromium-driver failed"
    );
    found().expect("chromium and chromedriver after installing them")
}

/// A venv with Selenium and Pillow (made once under the target dir, by the
/// one venv maker of the suite, `pyenv::venv`).
fn venv() -> PathBuf {
    crate::pyenv::venv(
        "pyenv-selenium-4.38.0",
        &[SELENIUM, PILLOW],
        "import importlib.metadata as m, selenium, PIL; \
         assert m.version('selenium') == '4.38.0' and m.version('pillow') == '11.3.0'",
    )
    .expect("a venv with selenium and pillow (PyPI is needed; the SKIPPED line above says why it failed)")
}

/// Where the screenshots are kept after the test (`target/tmp/dashboard/`).
fn artefacts() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard");
    std::fs::create_dir_all(&d).expect("artefact dir");
    d
}

/// One headless Chromium session, through `browser.py`.
pub(super) struct Browser {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    chromium: PathBuf,
    chromedriver: PathBuf,
    profile: tempfile::TempDir,
}

impl Browser {
    pub(super) fn start() -> Browser {
        let (chromium, chromedriver) = ensure_chromium();
        let py = venv();
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("system/browser.py");
        let mut child = Command::new(py)
            .arg(script)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("start browser.py");
        Browser {
            stdin: child.stdin.take().unwrap(),
            stdout: BufReader::new(child.stdout.take().unwrap()),
            child,
            chromium,
            chromedriver,
            profile: tempfile::tempdir().expect("profile dir"),
        }
    }

    pub(super) fn call(&mut self, cmd: &Value) -> Result<Value, String> {
        writeln!(self.stdin, "{cmd}").expect("write to browser.py");
        self.stdin.flush().expect("flush");
        let mut line = String::new();
        self.stdout
            .read_line(&mut line)
            .expect("read from browser.py");
        assert!(!line.is_empty(), "browser.py ended (after {cmd})");
        let v: Value = serde_json::from_str(&line).expect("a JSON answer");
        match v.get("error") {
            Some(e) => Err(e.as_str().unwrap_or_default().to_string()),
            None => Ok(v["ok"].clone()),
        }
    }

    #[track_caller]
    pub(super) fn ok(&mut self, cmd: Value) -> Value {
        self.call(&cmd)
            .unwrap_or_else(|e| panic!("browser: {e} (command {cmd})"))
    }

    /// A fresh window of `width`×`height` at `url`.
    pub(super) fn open(&mut self, url: &str, width: u32, height: u32) {
        let cmd = json!({
            "cmd": "open", "url": url, "width": width, "height": height,
            "chromium": self.chromium, "chromedriver": self.chromedriver,
            "profile": self.profile.path().join(format!("p{width}x{height}")),
        });
        let size = self.ok(cmd);
        assert_eq!(size, json!([width, height]), "viewport");
    }

    #[track_caller]
    pub(super) fn eval(&mut self, js: &str) -> Value {
        self.ok(json!({"cmd": "eval", "js": js}))
    }

    /// Polls `js` until its value is truthy; returns the value.
    #[track_caller]
    pub(super) fn wait(&mut self, js: &str) -> Value {
        self.ok(json!({"cmd": "wait", "js": js, "timeout_s": PATIENCE_S}))
    }

    #[track_caller]
    pub(super) fn click(&mut self, css: &str) {
        self.ok(json!({"cmd": "click", "css": css}));
    }

    #[track_caller]
    pub(super) fn type_into(&mut self, css: &str, text: &str) {
        self.ok(json!({"cmd": "type", "css": css, "text": text}));
    }

    /// Screenshots `css` (and the page) into the artefact dir; the number of
    /// the element's pixels off its background, and its pixel count.
    #[track_caller]
    pub(super) fn shot(&mut self, css: &str, name: &str) -> (u64, u64) {
        let dir = artefacts();
        let r = self.ok(json!({
            "cmd": "shot", "css": css,
            "path": dir.join(format!("{name}-element.png")),
            "page_path": dir.join(format!("{name}-page.png")),
        }));
        let n = r["width"].as_u64().unwrap() * r["height"].as_u64().unwrap();
        (r["differ"].as_u64().unwrap(), n)
    }

    /// Console messages at level SEVERE since the last call.
    pub(super) fn severe_logs(&mut self) -> Vec<String> {
        self.ok(json!({"cmd": "logs"}))
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["level"] == "SEVERE")
            .map(|e| e["message"].as_str().unwrap_or_default().to_string())
            .collect()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin, "{}", json!({"cmd": "quit"}));
        let _ = self.stdin.flush();
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
