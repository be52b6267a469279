//! The store on its own: writes, deletes, reopening, and damaged or foreign
//! records reported as errors.

use crate::common::{batch, engine, put};
use orient_engine::{RawStreamConfig, StreamSnapshot};
use orient_store::{DB_FILE, DecodeError, Flusher, LAYOUT_VERSION, Store, StoreError, codec};
use redb::{Database, ReadableDatabase, ReadableTable, TableDefinition};
use std::path::Path;
use std::sync::Arc;

const STREAMS: TableDefinition<&str, &[u8]> = TableDefinition::new("streams");
const META: TableDefinition<&str, u64> = TableDefinition::new("meta");

/// Snapshots of streams `ids`, each with `n` samples.
fn snapshots(ids: &[&str], n: u64) -> Vec<StreamSnapshot> {
    let e = engine();
    ids.iter()
        .map(|id| {
            put(&e, id, &RawStreamConfig::default());
            e.ingest(id, &batch(0, n)).unwrap();
            e.snapshot(id).unwrap()
        })
        .collect()
}

fn ids(v: &[StreamSnapshot]) -> Vec<&str> {
    v.iter().map(|s| s.id.as_str()).collect()
}

/// Writes `value` under `key` straight into the database (the store closed).
fn poke(dir: &Path, key: &str, value: &[u8]) {
    let db = Database::create(dir.join(DB_FILE)).unwrap();
    let txn = db.begin_write().unwrap();
    txn.open_table(STREAMS).unwrap().insert(key, value).unwrap();
    txn.commit().unwrap();
}

#[test]
fn write_then_load_sorted_by_id() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    assert!(store.load_all().unwrap().is_empty());
    let s = snapshots(&["b", "a", "c"], 4);
    let r = store.write(&s, &[]).unwrap();
    assert_eq!((r.streams, r.deleted), (3, 0));
    assert_eq!(
        r.bytes,
        s.iter()
            .map(|s| (codec::encoded_len(s) + s.history.len() * codec::HISTORY_ROW_BYTES) as u64)
            .sum::<u64>()
    );
    let back = store.load_all().unwrap();
    assert_eq!(ids(&back), ["a", "b", "c"]);
    for b in &back {
        assert_eq!(Some(b), s.iter().find(|s| s.id == b.id));
    }
}

#[test]
fn deletes_apply_before_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    store.write(&snapshots(&["a", "b", "c"], 2), &[]).unwrap();
    // Deleting a missing id is no error.
    let r = store
        .write(&[], &["b".to_string(), "missing".to_string()])
        .unwrap();
    assert_eq!(r.deleted, 2);
    assert_eq!(ids(&store.load_all().unwrap()), ["a", "c"]);
    // A delete and a snapshot of one id in one write: the snapshot wins.
    let newer = snapshots(&["c"], 9);
    store.write(&newer, &["c".to_string()]).unwrap();
    let back = store.load_all().unwrap();
    assert_eq!(ids(&back), ["a", "c"]);
    assert_eq!(back[1].counters.accepted, 9);
}

#[test]
fn reopen_after_drop_keeps_everything() {
    let dir = tempfile::tempdir().unwrap();
    let s = snapshots(&["x", "y"], 20);
    {
        let store = Store::open(dir.path()).unwrap();
        store.write(&s, &[]).unwrap();
    }
    let store = Store::open(dir.path()).unwrap();
    assert_eq!(store.load_all().unwrap(), s);
    assert_eq!(store.path(), dir.path().join(DB_FILE));
}

#[test]
fn open_creates_nested_dirs_and_refuses_a_second_open() {
    let dir = tempfile::tempdir().unwrap();
    let nested = dir.path().join("a/b/data");
    let store = Store::open(&nested).unwrap();
    assert!(nested.join(DB_FILE).is_file());
    assert!(matches!(Store::open(&nested), Err(StoreError::Open { .. })));
    drop(store);
    Store::open(&nested).unwrap();
}

#[test]
fn open_on_a_file_that_is_not_a_database_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(DB_FILE), b"not a redb file, not at all").unwrap();
    assert!(matches!(
        Store::open(dir.path()),
        Err(StoreError::Open { .. })
    ));
    // A file where the directory should be.
    let file = dir.path().join("plain");
    std::fs::write(&file, b"x").unwrap();
    assert!(matches!(
        Store::open(&file),
        Err(StoreError::CreateDir { .. })
    ));
}

#[test]
fn corrupted_value_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let good = snapshots(&["good"], 3);
    let mut flipped = codec::encode(&snapshots(&["flipped"], 3)[0]);
    flipped[40] ^= 0x10;
    Store::open(dir.path()).unwrap().write(&good, &[]).unwrap();
    poke(dir.path(), "flipped", &flipped);
    poke(dir.path(), "short", &[1, 0, 0]);
    poke(dir.path(), "empty", &[]);

    let store = Store::open(dir.path()).unwrap();
    match store.load_all() {
        Err(StoreError::Corrupt { id, source }) => {
            // Keys are read in order: "empty" is the first bad one.
            assert_eq!(id, "empty");
            assert!(matches!(source, DecodeError::Truncated { .. }));
        }
        other => panic!("expected Corrupt, got {other:?}"),
    }
    let l = store.load_lenient().unwrap();
    assert_eq!(ids(&l.streams), ["good"]);
    let bad: Vec<&str> = l.corrupt.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(bad, ["empty", "flipped", "short"]);
    assert!(matches!(l.corrupt[1].1, DecodeError::Checksum { .. }));
    // The message names the record.
    let msg = store.load_all().unwrap_err().to_string();
    assert!(msg.contains("\"empty\""), "{msg}");
}

#[test]
fn record_of_an_unknown_version_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut v = codec::encode(&snapshots(&["future"], 1)[0]);
    let n = v.len();
    v[0..2].copy_from_slice(&(codec::FORMAT_VERSION + 1).to_le_bytes());
    let crc = crc32fast::hash(&v[..n - 4]);
    v[n - 4..].copy_from_slice(&crc.to_le_bytes());
    drop(Store::open(dir.path()).unwrap());
    poke(dir.path(), "future", &v);
    let err = Store::open(dir.path()).unwrap().load_all().unwrap_err();
    assert!(
        matches!(
            err,
            StoreError::Corrupt {
                source: DecodeError::UnknownVersion { .. },
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn record_under_the_wrong_key_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    drop(Store::open(dir.path()).unwrap());
    poke(dir.path(), "b", &codec::encode(&snapshots(&["a"], 1)[0]));
    assert!(matches!(
        Store::open(dir.path()).unwrap().load_all(),
        Err(StoreError::Corrupt { .. })
    ));
}

#[test]
fn database_of_another_layout_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    drop(Store::open(dir.path()).unwrap());
    {
        let db = Database::create(dir.path().join(DB_FILE)).unwrap();
        let r = db.begin_read().unwrap();
        assert_eq!(
            r.open_table(META)
                .unwrap()
                .get("layout")
                .unwrap()
                .unwrap()
                .value(),
            LAYOUT_VERSION
        );
        drop(r);
        let txn = db.begin_write().unwrap();
        txn.open_table(META).unwrap().insert("layout", 99).unwrap();
        txn.commit().unwrap();
    }
    assert!(matches!(
        Store::open(dir.path()),
        Err(StoreError::UnsupportedLayout {
            found: 99,
            supported: LAYOUT_VERSION
        })
    ));
}

#[test]
fn write_refuses_an_invalid_id_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let mut s = snapshots(&["ok", "bad"], 1);
    s[1].id = "not/valid".into();
    assert!(matches!(
        store.write(&s, &[]),
        Err(StoreError::InvalidSnapshot { .. })
    ));
    assert!(store.load_all().unwrap().is_empty());
}

#[test]
fn flusher_writes_changes_deletes_and_replaces() {
    let dir = tempfile::tempdir().unwrap();
    let store = Arc::new(Store::open(dir.path()).unwrap());
    let f = Flusher::new(store.clone());
    let e = engine();
    for id in ["a", "b", "c"] {
        put(&e, id, &RawStreamConfig::default());
    }
    assert_eq!(f.flush(&e).unwrap().written.streams, 3);
    e.ingest("a", &batch(0, 5)).unwrap();
    e.delete("b").unwrap();
    let r = f.flush(&e).unwrap();
    assert_eq!((r.written.streams, r.written.deleted), (1, 1));
    // Delete then re-create between flushes: the new stream is what remains.
    e.delete("c").unwrap();
    put(
        &e,
        "c",
        &RawStreamConfig {
            max_rate: Some(3.0),
            ..Default::default()
        },
    );
    f.flush(&e).unwrap();
    // A replace resets the stream on disk too.
    put(&e, "a", &RawStreamConfig::default());
    f.flush(&e).unwrap();
    assert_eq!(f.flush(&e).unwrap().written, Default::default());

    drop((f, store));
    let back = Store::open(dir.path()).unwrap().load_all().unwrap();
    assert_eq!(ids(&back), ["a", "c"]);
    assert_eq!(back[0].counters.accepted, 0);
    assert_eq!(back[1].config.max_rate, 3.0);
    assert_eq!(back[1], e.snapshot("c").unwrap());
}
