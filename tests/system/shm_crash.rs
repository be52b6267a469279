//! Crash tests with real processes (`orient-shm-tool`): a publisher and a
//! subscriber killed with SIGKILL mid-stream, and a daemon killed with SIGKILL
//! and restarted while its clients keep running. The daemon side keeps working
//! and dead nodes are cleaned up.

use orient_engine::RawStreamConfig;
use orient_testkit::shm::{
    AttitudeClient, Daemon, GyroClient, ShmWorld, TIMEOUT, eventually, ramp,
};
use orient_wire::shm::Attitude;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// An `orient-shm-tool` child, killed on drop if it still runs (so that a
/// failing test leaves no publisher retrying for ever).
struct Tool(Child);

impl std::ops::Deref for Tool {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Tool {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Tool {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn tool(iox: &ShmWorld, args: &[&str]) -> Tool {
    Tool(
        Command::new(crate::support::bin("orient-shm-tool"))
            .args(args)
            .envs(iox.env())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn orient-shm-tool"),
    )
}

/// Reads lines until one satisfies `f`.
fn read_until(
    out: &mut BufReader<ChildStdout>,
    what: &str,
    mut f: impl FnMut(&str) -> bool,
) -> String {
    let start = Instant::now();
    let mut line = String::new();
    loop {
        line.clear();
        let n = out.read_line(&mut line).expect("read child stdout");
        assert!(n > 0, "child closed stdout before {what}");
        if f(line.trim()) {
            return line.trim().to_string();
        }
        assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}");
    }
}

fn kill9(mut c: Tool) {
    c.kill().expect("SIGKILL"); // std's kill is SIGKILL on Unix
    let status = c.wait().expect("reap");
    assert!(!status.success());
}

#[test]
fn publisher_killed_mid_stream_leaves_nothing_that_breaks_the_next() {
    let iox = ShmWorld::new("kill-pub");
    let d = Daemon::start(&iox);
    let key = d.create("p", &RawStreamConfig::default());
    let mut child = tool(
        &iox,
        &[
            "publish",
            "--key",
            &key.to_string(),
            "--batch",
            "5",
            "--period-ms",
            "1",
        ],
    );
    let mut out = BufReader::new(child.stdout.take().unwrap());
    read_until(&mut out, "20 batches", |l| l.starts_with("sent 20 "));
    // "sent" means published, not yet applied: wait until the daemon has
    // applied some, so that the kill really lands mid-stream.
    eventually("the daemon to apply 10 batches", || {
        (d.engine.view("p").unwrap().counters.accepted >= 50).then_some(())
    });
    kill9(child);
    let before = d.engine.view("p").unwrap().counters.accepted;
    assert!(before >= 50);
    // Batches are atomic: the kill never leaves half a batch applied.
    assert_eq!(before % 5, 0, "accepted {before}");
    eventually("the dead publisher's node to be cleaned up", || {
        (d.stats().dead_nodes_cleaned >= 1).then_some(())
    });
    // The next publisher (times after the first's) streams normally.
    let mut next = tool(
        &iox,
        &[
            "publish",
            "--key",
            &key.to_string(),
            "--batch",
            "10",
            "--period-ms",
            "0",
            "--count",
            "300",
            "--t0-ns",
            "1000000000000",
        ],
    );
    assert!(next.wait().expect("second publisher").success());
    eventually("the second publisher's samples", || {
        let now = d.engine.view("p").unwrap().counters.accepted;
        (now >= before + 300).then_some(())
    });
    let v = d.engine.view("p").unwrap();
    assert_eq!(v.counters.rejected, [0; 5], "nothing rejected");
}

#[test]
fn subscriber_killed_mid_stream_does_not_block_the_daemon() {
    let iox = ShmWorld::new("kill-sub");
    let d = Daemon::start(&iox);
    let key = d.create("s", &RawStreamConfig::default());
    let client = GyroClient::new(&iox, 16);
    client.send(key, 1, &ramp(0, 1, 1));
    client.result(1);
    let mut child = tool(&iox, &["subscribe", "--key", &key.to_string()]);
    let mut out = BufReader::new(child.stdout.take().unwrap());
    for seq in 2..=50 {
        client.send(key, seq, &ramp(seq, 1, 1));
        client.result(seq);
    }
    read_until(&mut out, "an attitude line", |l| l.contains("\"samples\":"));
    kill9(child);
    // Keep streaming hard: the dead subscriber's full buffer must not stall us.
    let n = 3_000;
    for seq in 51..=n {
        while client.send(key, seq, &ramp(seq, 1, 1)) == 0 {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    assert_eq!(client.result(n).status, orient_wire::shm::STATUS_ACCEPTED);
    assert_eq!(d.engine.view("s").unwrap().counters.accepted, n);
    eventually("the dead subscriber's node to be cleaned up", || {
        (d.stats().dead_nodes_cleaned >= 1).then_some(())
    });
    // A new subscriber gets the latest value.
    let sub = AttitudeClient::new(&iox, key);
    sub.wait_for("the latest attitude", |a| a.samples == n);
}

#[test]
fn daemon_killed_and_restarted_while_clients_run() {
    let iox = ShmWorld::new("kill-daemon");
    let serve = || {
        let mut c = tool(&iox, &["serve", "--stream", "robot"]);
        let mut out = BufReader::new(c.stdout.take().unwrap());
        let line = read_until(&mut out, "the stream key", |l| {
            l.starts_with("stream robot ")
        });
        let key: u64 = line.rsplit(' ').next().unwrap().parse().unwrap();
        read_until(&mut out, "ready", |l| l == "ready");
        (c, out, key)
    };
    let (daemon, _out, key) = serve();
    // A publisher process that retries undelivered batches, and a subscriber here.
    let mut publisher = tool(
        &iox,
        &[
            "publish",
            "--key",
            &key.to_string(),
            "--batch",
            "4",
            "--period-ms",
            "2",
            "--count",
            "4000",
        ],
    );
    let sub = AttitudeClient::new(&iox, key);
    // The publisher's sample j is at t0 + j ms (t0 = 1 ms): a daemon that has
    // had every sample from the first counts t_ns / 1 ms of them. The first
    // daemon did; the restarted one starts its stream fresh (no persistence
    // in the tool) while the times go on, so it counts fewer. That tells
    // their attitudes apart whatever the timing: a subscriber that drains
    // late (a loaded machine) finds only the newest 16 in its buffer.
    let ms = |a: &Attitude| a.t_ns / 1_000_000;
    let before = sub.wait_for("attitudes from the first daemon", |a| a.samples >= 40);
    assert_eq!(
        before.samples,
        ms(&before),
        "the first daemon had every sample"
    );
    kill9(daemon);

    // Restart on the same prefix: the dead daemon's ports are cleaned up at start.
    let (mut daemon2, mut out2, key2) = serve();
    assert_eq!(key2, key, "shm_key is stable for the id");
    // The running clients reach it: the publisher's batches are applied
    // (samples > 0) and the subscriber receives its attitudes.
    let first = sub.wait_for("attitudes from the restarted daemon", |a| {
        a.samples > 0 && a.samples < ms(a)
    });
    sub.wait_for("the restarted daemon to keep going", |a| {
        a.samples >= first.samples + 40
    });
    assert!(
        publisher.wait().expect("publisher").success(),
        "publisher survived the restart"
    );
    // Graceful stop of the new daemon: it reports what it accepted.
    drop(daemon2.stdin.take());
    let line = read_until(&mut out2, "the stop report", |l| l.starts_with("stopped "));
    assert!(daemon2.wait().expect("daemon").success());
    let accepted: u64 = line
        .split_whitespace()
        .find_map(|w| w.strip_prefix("accepted="))
        .unwrap()
        .parse()
        .unwrap();
    assert!(accepted >= 40, "{line}");
    let _ = std::io::stdout().flush();
}
