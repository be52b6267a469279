//! Crash safety: a child process (this test binary, in child mode) ingests and
//! group-commits in a loop and is killed with SIGKILL mid-write; the store
//! must then load without error, with every acknowledged batch in it and every
//! stream exactly a state it had (its state record and its incrementally
//! written history rows agree: the newest entry is the last sample, the kept
//! window is the one the engine had). Three kill/restart cycles on one store.

// The store tests' helpers (engines, configs, batches, the consistency check).
#[path = "../../crates/orient-store/tests/store/common.rs"]
mod common;

use common::{all_configs, batch, check_consistent, engine, put};
use orient_store::{GroupCommitter, Store};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The child's configuration of stream `raw`: a longer history than the shared
/// configs (bigger writes, and a window that is trimmed while the test runs).
fn child_config(raw: &orient_engine::RawStreamConfig) -> orient_engine::RawStreamConfig {
    orient_engine::RawStreamConfig {
        history_s: Some(5.0),
        ..*raw
    }
}

/// The state stream `s` had after its first `s.counters.accepted` samples,
/// computed afresh: the restored stream must be exactly that, history included
/// (same entries, the same kept window, newest = last sample).
fn replayed(s: &orient_engine::StreamSnapshot) -> orient_engine::StreamSnapshot {
    let (_, raw) = all_configs()
        .into_iter()
        .find(|(id, _)| *id == s.id)
        .expect("a known stream");
    let e = engine();
    put(&e, &s.id, &child_config(&raw));
    let mut n = 0;
    while n < s.counters.accepted {
        e.ingest(&s.id, &batch(n, BATCH)).unwrap();
        n += BATCH;
    }
    orient_engine::StreamSnapshot {
        epoch: s.epoch,
        shm_key: s.shm_key,
        ..e.snapshot(&s.id).unwrap()
    }
}

/// Set (to the data dir) in the child's environment: selects child mode.
const CHILD_ENV: &str = "ORIENT_STORE_CRASH_CHILD_DIR";
/// Samples per batch in the child.
const BATCH: u64 = 20;
/// The child gives up on its own after this long (if the parent died).
const CHILD_MAX_RUN: Duration = Duration::from_secs(60);

/// Child mode of [`killed_mid_write_keeps_every_acknowledged_batch`]; a no-op
/// in a normal test run. Restores the store, then one thread per stream
/// ingests a batch, commits it, and prints `ack ID COUNT` — until killed.
#[test]
fn crash_child_mode() {
    let Some(dir) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let dir = Path::new(&dir);
    let store = Arc::new(Store::open(dir).expect("child: open"));
    let e = Arc::new(engine());
    store.restore_into(&e).expect("child: restore");
    let configs = all_configs();
    for (id, raw) in &configs {
        if e.view(id).is_err() {
            put(&e, id, &child_config(raw));
        }
    }
    let gc = GroupCommitter::spawn(store, e.clone()).expect("child: committer");
    let start = Instant::now();
    std::thread::scope(|sc| {
        for (id, _) in &configs {
            let (e, gc) = (&e, &gc);
            sc.spawn(move || {
                while start.elapsed() < CHILD_MAX_RUN {
                    let n = e.view(id).unwrap().counters.accepted;
                    e.ingest(id, &batch(n, BATCH)).unwrap();
                    gc.commit().unwrap();
                    let mut out = std::io::stdout().lock();
                    writeln!(out, "ack {id} {}", n + BATCH).unwrap();
                    out.flush().unwrap();
                }
            });
        }
    });
}

/// Reads `ack ID COUNT` lines, keeping each stream's largest count; returns
/// how many acks were read. Stops after `limit` acks (or at end of output).
fn read_acks(
    lines: &mut impl Iterator<Item = std::io::Result<String>>,
    acked: &mut BTreeMap<String, u64>,
    limit: usize,
) -> usize {
    let mut n = 0;
    while n < limit {
        let Some(Ok(line)) = lines.next() else { break };
        let mut w = line.split_whitespace();
        if w.next() != Some("ack") {
            continue; // libtest's own lines
        }
        let (Some(id), Some(count)) = (w.next(), w.next()) else {
            continue; // a line cut by the kill cannot be an acknowledged one
        };
        let count: u64 = count.parse().expect("count");
        let e = acked.entry(id.to_string()).or_default();
        *e = (*e).max(count);
        n += 1;
    }
    n
}

#[test]
fn killed_mid_write_keeps_every_acknowledged_batch() {
    let dir = tempfile::tempdir().unwrap();
    let exe = std::env::current_exe().unwrap();
    let mut acked = BTreeMap::new();
    let mut trimmed = false;
    for cycle in 0..3 {
        let mut child = Command::new(&exe)
            .args([
                "--exact",
                "store_crash::crash_child_mode",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, dir.path())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let before = read_acks(&mut lines, &mut acked, 120 + 41 * cycle);
        child.kill().unwrap(); // SIGKILL
        // Acks the child printed before it died are acknowledged too.
        let after = read_acks(&mut lines, &mut acked, usize::MAX);
        let status = child.wait().unwrap();
        assert!(
            before >= 120,
            "cycle {cycle}: the child stopped early ({status})"
        );
        println!("cycle {cycle}: {before} + {after} acks, then killed");

        let store = Store::open(dir.path()).expect("reopen after kill");
        let all = store.load_all().expect("load after kill");
        assert_eq!(all.len(), all_configs().len());
        for s in &all {
            check_consistent(s);
            let min = acked.get(&s.id).copied().unwrap_or(0);
            assert!(
                s.counters.accepted >= min,
                "cycle {cycle}: {} has {} samples, {min} were acknowledged",
                s.id,
                s.counters.accepted
            );
            assert_eq!(s.counters.accepted % BATCH, 0, "whole batches only");
            let want = replayed(s);
            assert_eq!(s, &want, "cycle {cycle}: {} is a state it really had", s.id);
            trimmed |= s.history.len() < s.counters.accepted as usize;
        }
    }
    assert_eq!(acked.len(), all_configs().len());
    assert!(trimmed, "some kept window moved (rows were deleted)");
}
