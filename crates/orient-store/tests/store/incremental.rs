//! Incremental history persistence: a write appends only the entries newer
//! than what is on disk and deletes those that left the kept window; replaced,
//! deleted and foreign streams are rewritten or removed in full; damaged rows
//! are load errors.

use crate::common::{batch, engine, put};
use orient_engine::{RawStreamConfig, StreamSnapshot};
use orient_store::codec::{self, HISTORY_ROW_BYTES};
use orient_store::{DB_FILE, DecodeError, Flusher, LAYOUT_VERSION, Store, StoreError};
use redb::{Database, ReadableDatabase, ReadableTable, TableDefinition};
use std::path::Path;
use std::sync::Arc;

const HISTORY: TableDefinition<(&str, u64), &[u8]> = TableDefinition::new("history");
const META: TableDefinition<&str, u64> = TableDefinition::new("meta");

/// 100 s of history at 100 Hz: 10,001 entries once full.
fn long_history() -> RawStreamConfig {
    RawStreamConfig {
        history_s: Some(100.0),
        ..Default::default()
    }
}

/// The `(id, t_ns)` keys of every history row (the store closed).
fn row_keys(dir: &Path) -> Vec<(String, u64)> {
    let db = Database::create(dir.join(DB_FILE)).unwrap();
    let r = db.begin_read().unwrap();
    let t = r.open_table(HISTORY).unwrap();
    t.iter()
        .unwrap()
        .map(|row| {
            let (k, _) = row.unwrap();
            let (id, t) = k.value();
            (id.to_string(), t)
        })
        .collect()
}

fn times(s: &StreamSnapshot) -> Vec<(String, u64)> {
    s.history.iter().map(|e| (s.id.clone(), e.t_ns)).collect()
}

#[test]
fn a_write_after_ten_samples_costs_ten_rows_and_the_record() {
    let dir = tempfile::tempdir().unwrap();
    let store = Arc::new(Store::open(dir.path()).unwrap());
    let f = Flusher::new(store.clone());
    let e = engine();
    put(&e, "big", &long_history());
    e.ingest("big", &batch(0, 20_000)).unwrap();
    let snap = e.snapshot("big").unwrap();
    assert_eq!(snap.history.len(), 10_001, "the window is full");
    let record = codec::encoded_len(&snap) as u64;
    let first = f.flush(&e).unwrap().written.bytes;
    assert_eq!(first, record + 10_001 * HISTORY_ROW_BYTES as u64);

    e.ingest("big", &batch(20_000, 10)).unwrap();
    let second = f.flush(&e).unwrap().written.bytes;
    assert_eq!(second, record + 10 * HISTORY_ROW_BYTES as u64);
    assert!(second < 10 * 64 + record, "{second}");
    println!("10,001 entries: first write {first} B, after 10 samples {second} B");

    // What is on disk is exactly the stream: its window moved by 10.
    let now = e.snapshot("big").unwrap();
    assert_eq!(now.history.len(), 10_001);
    assert_eq!(store.load_all().unwrap(), vec![now.clone()]);
    drop((f, store));
    assert_eq!(row_keys(dir.path()), times(&now));

    // A reopened store knows what is on disk once it has loaded it (as the
    // daemon does at start-up), and writes only the new entries.
    let store = Store::open(dir.path()).unwrap();
    assert_eq!(store.load_all().unwrap(), vec![now.clone()]);
    e.ingest("big", &batch(20_010, 3)).unwrap();
    let now = e.snapshot("big").unwrap();
    let r = store.write(std::slice::from_ref(&now), &[]).unwrap();
    assert_eq!(r.bytes, record + 3 * HISTORY_ROW_BYTES as u64);
    assert_eq!(store.load_all().unwrap(), vec![now.clone()]);
    drop(store);
    // One that has not loaded it cannot vouch for the rows: it writes the
    // stream in full once, then incrementally.
    let store = Store::open(dir.path()).unwrap();
    e.ingest("big", &batch(20_013, 2)).unwrap();
    let now = e.snapshot("big").unwrap();
    let r = store.write(std::slice::from_ref(&now), &[]).unwrap();
    assert_eq!(r.bytes, first);
    e.ingest("big", &batch(20_015, 2)).unwrap();
    let now = e.snapshot("big").unwrap();
    let r = store.write(std::slice::from_ref(&now), &[]).unwrap();
    assert_eq!(r.bytes, record + 2 * HISTORY_ROW_BYTES as u64);
    // Writing the same state again appends nothing.
    let r = store.write(std::slice::from_ref(&now), &[]).unwrap();
    assert_eq!(r.bytes, record);
    drop(store);
    assert_eq!(row_keys(dir.path()), times(&now));
}

#[test]
fn a_replaced_stream_whose_times_restart_is_rewritten() {
    let dir = tempfile::tempdir().unwrap();
    let store = Arc::new(Store::open(dir.path()).unwrap());
    let f = Flusher::new(store.clone());
    let e = engine();
    put(&e, "r", &RawStreamConfig::default());
    put(&e, "other", &RawStreamConfig::default());
    e.ingest("r", &batch(0, 300)).unwrap();
    e.ingest("other", &batch(0, 4)).unwrap();
    f.flush(&e).unwrap();
    // PUT resets it; the new times are all at or below the old newest.
    put(&e, "r", &RawStreamConfig::default());
    e.ingest("r", &batch(0, 5)).unwrap();
    let r = f.flush(&e).unwrap();
    let snap = e.snapshot("r").unwrap();
    assert_eq!(snap.history.len(), 5);
    assert_eq!(
        r.written.bytes,
        (codec::encoded_len(&snap) + 5 * HISTORY_ROW_BYTES) as u64
    );
    let back = store.load_all().unwrap();
    assert_eq!(back[1], snap);
    // A replace with nothing ingested since: no rows at all.
    put(&e, "r", &RawStreamConfig::default());
    f.flush(&e).unwrap();
    assert!(store.load_all().unwrap()[1].history.is_empty());
    drop((f, store));
    assert_eq!(row_keys(dir.path()), times(&e.snapshot("other").unwrap()));
}

#[test]
fn deleting_a_stream_deletes_its_rows() {
    let dir = tempfile::tempdir().unwrap();
    let store = Arc::new(Store::open(dir.path()).unwrap());
    let f = Flusher::new(store.clone());
    let e = engine();
    for id in ["a", "b", "c"] {
        put(&e, id, &RawStreamConfig::default());
        e.ingest(id, &batch(0, 7)).unwrap();
    }
    f.flush(&e).unwrap();
    e.delete("b").unwrap();
    // Deleted and re-created before the flush: only the new stream's rows.
    e.delete("c").unwrap();
    put(&e, "c", &RawStreamConfig::default());
    e.ingest("c", &batch(100, 2)).unwrap();
    f.flush(&e).unwrap();
    drop((f, store));
    let mut want = times(&e.snapshot("a").unwrap());
    want.extend(times(&e.snapshot("c").unwrap()));
    assert_eq!(row_keys(dir.path()), want);
}

#[test]
fn a_stream_of_another_engine_with_the_same_epoch_is_rewritten() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let (a, b) = (engine(), engine());
    put(&a, "x", &RawStreamConfig::default());
    a.ingest("x", &batch(0, 50)).unwrap();
    // Same id, same epoch (both engines' first stream), other samples.
    put(
        &b,
        "x",
        &RawStreamConfig {
            initial_attitude: Some([0.0, 0.0, 0.6, 0.8]),
            ..Default::default()
        },
    );
    b.ingest("x", &batch(0, 60)).unwrap();
    let (sa, sb) = (a.snapshot("x").unwrap(), b.snapshot("x").unwrap());
    assert_eq!(sa.epoch, sb.epoch);
    store.write(&[sa], &[]).unwrap();
    let r = store.write(std::slice::from_ref(&sb), &[]).unwrap();
    assert_eq!(
        r.bytes,
        (codec::encoded_len(&sb) + sb.history.len() * HISTORY_ROW_BYTES) as u64
    );
    assert_eq!(store.load_all().unwrap(), vec![sb.clone()]);
    // An older snapshot of the same stream is written in full too.
    let older = {
        let c = engine();
        put(&c, "x", &RawStreamConfig::default());
        c.ingest("x", &batch(0, 20)).unwrap();
        c.snapshot("x").unwrap()
    };
    store.write(std::slice::from_ref(&older), &[]).unwrap();
    assert_eq!(store.load_all().unwrap(), vec![older]);
}

/// Applies `f` to the history table directly (the store closed).
fn with_history(dir: &Path, f: impl FnOnce(&mut redb::Table<(&str, u64), &[u8]>)) {
    let db = Database::create(dir.join(DB_FILE)).unwrap();
    let txn = db.begin_write().unwrap();
    f(&mut txn.open_table(HISTORY).unwrap());
    txn.commit().unwrap();
}

#[test]
fn damaged_missing_and_orphan_rows_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e = engine();
    for id in ["a-flipped", "b-good", "c-missing", "d-extra"] {
        put(&e, id, &RawStreamConfig::default());
        e.ingest(id, &batch(0, 5)).unwrap();
    }
    let good = e.snapshot("b-good").unwrap();
    Store::open(dir.path())
        .unwrap()
        .write(&e.take_dirty(), &[])
        .unwrap();
    let t = |k: u64| k * crate::common::DT_NS;
    with_history(dir.path(), |h| {
        let mut row = h
            .get(("a-flipped", t(3)))
            .unwrap()
            .unwrap()
            .value()
            .to_vec();
        row[7] ^= 0x20;
        h.insert(("a-flipped", t(3)), row.as_slice()).unwrap();
        h.remove(("c-missing", t(2))).unwrap();
        // A well-formed row beyond the record's kept range.
        let extra = orient_engine::HistoryEntry {
            t_ns: t(9),
            ..good.history[0]
        };
        let row = codec::encode_row("d-extra", &extra);
        h.insert(("d-extra", t(9)), row.as_slice()).unwrap();
        // Rows of streams that have no record: before, between and after.
        for id in ["0-orphan", "bb-orphan", "z-orphan"] {
            h.insert((id, 1), row.as_slice()).unwrap();
        }
    });
    let store = Store::open(dir.path()).unwrap();
    match store.load_all() {
        Err(StoreError::Corrupt { id, .. }) => assert_eq!(id, "0-orphan"),
        other => panic!("expected Corrupt, got {other:?}"),
    }
    let l = store.load_lenient().unwrap();
    assert_eq!(l.streams, vec![good]);
    let bad: Vec<&str> = l.corrupt.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        bad,
        [
            "0-orphan",
            "a-flipped",
            "bb-orphan",
            "c-missing",
            "d-extra",
            "z-orphan"
        ]
    );
    assert!(matches!(l.corrupt[1].1, DecodeError::Checksum { .. }));
    for i in [0, 2, 3, 4, 5] {
        assert!(
            matches!(
                l.corrupt[i].1,
                DecodeError::Invalid {
                    field: "history",
                    ..
                }
            ),
            "{:?}",
            l.corrupt[i]
        );
    }
    // Writing damaged streams again (the store cannot vouch for their rows)
    // replaces all of their rows.
    let mut fixed = Vec::new();
    for id in ["a-flipped", "c-missing", "d-extra"] {
        e.ingest(id, &batch(5, 1)).unwrap();
        fixed.push(e.snapshot(id).unwrap());
    }
    store.write(&fixed, &[]).unwrap();
    let l = store.load_lenient().unwrap();
    for s in &fixed {
        assert!(l.streams.contains(s), "{}", s.id);
    }
    assert_eq!(l.corrupt.len(), 3, "the orphans remain");
}

#[test]
fn a_database_of_the_old_layout_is_refused_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    {
        let db = Database::create(dir.path().join(DB_FILE)).unwrap();
        let txn = db.begin_write().unwrap();
        txn.open_table(META).unwrap().insert("layout", 1).unwrap();
        txn.commit().unwrap();
    }
    let err = Store::open(dir.path()).unwrap_err();
    assert!(
        matches!(
            err,
            StoreError::UnsupportedLayout {
                found: 1,
                supported: LAYOUT_VERSION
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("version 1") && msg.contains("not migrated"),
        "{msg}"
    );
}
