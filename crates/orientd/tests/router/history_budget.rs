//! The global history budget (`--max-history-mb`, issue #14 sweep) through
//! the router: the kept history never passes it, a create while it is full
//! is 507 problem+json with the budget in the detail and changes nothing,
//! and a replace or delete gives its share back.

use crate::common::*;
use serde_json::{Value, json};

const MIB: u64 = 1 << 20;
/// 1 MiB of 64-byte entries.
const BUDGET_ENTRIES: u64 = MIB / 64;
const MS: u64 = 1_000_000;

fn daemon_with_budget(bytes: usize) -> Daemon {
    Daemon::with(orientd::Config {
        max_history_bytes: bytes,
        ..orientd::Config::for_tests()
    })
}

async fn history_gauges(d: &Daemon) -> (f64, f64) {
    let text = d.get("/metrics").await.text();
    let used = crate::metrics::metric(&text, "orientd_history_bytes").expect("history_bytes");
    let budget = crate::metrics::metric(&text, "orientd_history_budget_bytes").expect("budget");
    (used, budget)
}

/// Posts `n` samples at 1 kHz from `t0_ms`, in batches of 5,000.
async fn post_run(d: &Daemon, id: &str, t0_ms: u64, n: u64) {
    for start in (0..n).step_by(5000) {
        let batch: Vec<(u64, [f64; 3])> = (start..(start + 5000).min(n))
            .map(|k| ((t0_ms + k) * MS, [0.0, 0.0, 0.1]))
            .collect();
        d.post_ok(id, &batch).await;
    }
}

async fn kept(d: &Daemon, id: &str) -> Vec<u64> {
    let page = d.get(&format!("/v1/streams/{id}/history")).await.ok(200);
    page["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["t_ns"].as_u64().unwrap())
        .collect()
}

#[tokio::test]
async fn kept_history_stays_within_the_budget_and_a_full_budget_refuses_creates() {
    let d = daemon_with_budget(MIB as usize);
    assert_eq!(history_gauges(&d).await, (0.0, MIB as f64));
    d.put("a", &json!({"history_s": 3600.0})).await;
    d.put("b", &json!({"history_s": 3600.0})).await;
    // 20,000 samples at 1 kHz: 20 s, all inside history_s, but only 16,384
    // entries fit in 1 MiB, and `b` holds one.
    post_run(&d, "a", 1, 20_000).await;
    let (used, _) = history_gauges(&d).await;
    assert_eq!(used, MIB as f64, "the budget is used up, not passed");
    let t = kept(&d, "a").await;
    assert_eq!(t.len() as u64, BUDGET_ENTRIES - 1, "one entry is b's");
    assert_eq!(*t.last().unwrap(), 20_000 * MS, "the newest is kept");
    assert_eq!(t[0], (20_000 - BUDGET_ENTRIES + 2) * MS, "the oldest went");
    let r = d.get(&format!("/v1/streams/a/attitude?t_ns={}", MS)).await;
    r.problem(422);

    // A create now: 507, the budget in the detail, nothing created.
    let before = d.get("/v1/streams").await.ok(200);
    let r = d.json("PUT", "/v1/streams/c", &json!({})).await;
    let p = r.problem(507);
    let detail = p["detail"].as_str().unwrap();
    assert!(
        detail.contains("1 MiB") && detail.contains("1048576"),
        "{detail}"
    );
    assert_eq!(d.get("/v1/streams").await.ok(200), before);
    d.get("/v1/streams/c").await.problem(404);

    // `b` still keeps its newest sample, and queries it.
    d.post_ok("b", &[(MS, [0.0; 3]), (2 * MS, [0.0; 3])]).await;
    assert_eq!(kept(&d, "b").await, vec![2 * MS]);
    d.get(&format!("/v1/streams/b/attitude?t_ns={}", 2 * MS))
        .await
        .ok(200);

    // A replace (which never needs the budget) gives a's share back.
    let r = d.json("PUT", "/v1/streams/a", &json!({})).await;
    assert_eq!(r.status.as_u16(), 200, "{}", r.text());
    let (used, _) = history_gauges(&d).await;
    assert!(used <= 3.0 * 64.0, "{used}");
    d.put("c", &json!({})).await;
}

#[tokio::test]
async fn a_delete_gives_the_history_back() {
    let d = daemon_with_budget(MIB as usize);
    d.put("a", &json!({"history_s": 3600.0})).await;
    post_run(&d, "a", 1, 17_000).await;
    d.json("PUT", "/v1/streams/b", &json!({}))
        .await
        .problem(507);
    let r = d.call("DELETE", "/v1/streams/a", None, Vec::new()).await;
    assert_eq!(r.status.as_u16(), 204);
    assert_eq!(history_gauges(&d).await.0, 0.0);
    d.put("b", &json!({})).await;
    // Within the budget, history_s decides alone: 10 s at 1 kHz is kept whole.
    post_run(&d, "b", 1, 12_000).await;
    let t = kept(&d, "b").await;
    assert_eq!(t.first(), Some(&(2_000 * MS)), "10 s behind the newest");
    assert_eq!(t.len(), 10_001);
}

#[tokio::test]
async fn the_budget_is_shared_first_come() {
    // Two streams each wanting 12,000 entries of a 16,384 budget: the first
    // keeps its whole window (and no more than it uses), the second what is
    // left, and together they never pass it.
    let d = daemon_with_budget(MIB as usize);
    for id in ["a", "b"] {
        d.put(id, &json!({"history_s": 3600.0})).await;
    }
    post_run(&d, "a", 1, 12_000).await;
    post_run(&d, "b", 1, 12_000).await;
    let (a, b) = (
        kept(&d, "a").await.len() as u64,
        kept(&d, "b").await.len() as u64,
    );
    assert_eq!(a, 12_000);
    assert_eq!(b, BUDGET_ENTRIES - 12_000, "b keeps what a left");
    assert_eq!(*kept(&d, "b").await.last().unwrap(), 12_000 * MS);
    let (used, budget) = history_gauges(&d).await;
    assert!(used <= budget, "{used} > {budget}");
    let v: Value = d.describe("b").await;
    assert_eq!(
        v["counters"]["accepted"], 12_000,
        "every sample was applied"
    );
}
