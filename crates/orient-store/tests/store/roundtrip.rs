//! Round trips through the store: a restored stream continues bit for bit as
//! the original, for every integrator and frame.

use crate::common::{all_configs, batch, engine, put};
use orient_engine::{Engine, RawBody, RawStreamConfig};
use orient_engine::{Sample, StreamSnapshot};
use orient_store::{Flusher, Store};
use std::sync::Arc;

/// Persists `a` through a store that is then closed, and restores it into a
/// fresh engine from a reopened store.
fn persist_and_restore(a: &Engine) -> Engine {
    let dir = tempfile::tempdir().unwrap();
    {
        let store = Arc::new(Store::open(dir.path()).unwrap());
        let r = Flusher::new(store).flush(a).unwrap();
        assert_eq!(r.written.streams, a.len());
        assert!(r.written.bytes > 0);
    }
    let store = Store::open(dir.path()).unwrap();
    let b = engine();
    assert_eq!(store.restore_into(&b).unwrap(), a.len());
    b
}

fn check_same(a: &Engine, b: &Engine, id: &str, when: &str) {
    let (sa, sb) = (a.snapshot(id).unwrap(), b.snapshot(id).unwrap());
    assert_eq!(sa, sb, "{id} {when}");
    assert_eq!(bits(&sa), bits(&sb), "{id} {when}: bits");
    assert_eq!(a.view(id).unwrap(), b.view(id).unwrap(), "{id} {when}");
    assert_eq!(
        a.attitude(id).unwrap(),
        b.attitude(id).unwrap(),
        "{id} {when}"
    );
}

#[test]
fn restored_streams_continue_bit_identically_for_every_integrator_and_frame() {
    let a = engine();
    let configs = all_configs();
    for (id, raw) in &configs {
        put(&a, id, raw);
        a.ingest(id, &batch(0, 30)).unwrap();
        // A gap (> max_gap_s) and a rejected batch, so gaps and rejection
        // counters are non-zero.
        a.ingest(id, &batch_after_gap(30, 7, 200_000_000)).unwrap();
        assert!(a.ingest(id, &batch(0, 3)).is_err());
        assert!(a.snapshot(id).unwrap().counters.gaps > 0);
    }
    let b = persist_and_restore(&a);
    for (id, _) in &configs {
        check_same(&a, &b, id, "after restore");
        let s = a.snapshot(id).unwrap();
        assert!(!s.history.is_empty() && s.history.len() < 37, "trimmed");
        // History queries answer the same inside the kept range.
        let (lo, hi) = (s.history[0].t_ns, s.history[s.history.len() - 1].t_ns);
        for t in [lo, (lo + hi) / 2 + 1, hi] {
            assert_eq!(a.attitude_at(id, t).unwrap(), b.attitude_at(id, t).unwrap());
        }
        for round in 0..3 {
            let more = batch_after_gap(37 + 11 * round, 11, 200_000_000);
            let (ra, rb) = (a.ingest(id, &more).unwrap(), b.ingest(id, &more).unwrap());
            assert_eq!(ra, rb);
            check_same(&a, &b, id, &format!("after continuing {round}"));
        }
    }
}

#[test]
fn fresh_short_and_patched_streams_round_trip() {
    let a = engine();
    put(&a, "fresh", &RawStreamConfig::default());
    put(&a, "one", &RawStreamConfig::default());
    a.ingest("one", &batch(0, 1)).unwrap();
    put(&a, "two", &RawStreamConfig::default());
    a.ingest("two", &batch(0, 2)).unwrap();
    put(&a, "patched", &RawStreamConfig::default());
    a.ingest("patched", &batch(0, 5)).unwrap();
    a.patch_body(
        "patched",
        &RawBody {
            mass: Some(7.0),
            ..Default::default()
        },
    )
    .unwrap();
    let b = persist_and_restore(&a);
    for id in ["fresh", "one", "two", "patched"] {
        check_same(&a, &b, id, "after restore");
        let n = a.snapshot(id).unwrap().counters.accepted;
        a.ingest(id, &batch(n, 4)).unwrap();
        b.ingest(id, &batch(n, 4)).unwrap();
        check_same(&a, &b, id, "after continuing");
    }
    assert_eq!(b.view("patched").unwrap().config.body.mass_kg, 7.0);
    assert_eq!(
        a.view("one").unwrap().shm_key,
        b.view("one").unwrap().shm_key
    );
}

/// As [`batch`], with the first sample `gap_ns` late (to cross `max_gap_s`).
fn batch_after_gap(from: u64, n: u64, gap_ns: u64) -> Vec<Sample> {
    let mut b = batch(from, n);
    for s in &mut b {
        s.t_ns += gap_ns;
    }
    b
}

/// The snapshot's encoding (state record, then every history row): equal
/// bytes mean bit-identical snapshots.
fn bits(s: &StreamSnapshot) -> Vec<u8> {
    let mut b = orient_store::codec::encode(s);
    for e in &s.history {
        b.extend_from_slice(&e.t_ns.to_le_bytes());
        b.extend_from_slice(&orient_store::codec::encode_row(&s.id, e));
    }
    b
}
