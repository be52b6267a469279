//! Group commit: many threads committing their own streams, sharing
//! transactions; every acknowledged batch is on disk.

use crate::common::{batch, check_consistent, engine, put};
use orient_engine::{Engine, RawStreamConfig};
use orient_store::{GroupCommitter, RoundReport, Store};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc};

const THREADS: usize = 16;
const BATCHES: u64 = 40;
const BATCH: u64 = 25;

fn stream(i: usize) -> String {
    format!("imu-{i:02}")
}

#[test]
fn sixteen_threads_every_acknowledged_batch_is_on_disk() {
    let dir = tempfile::tempdir().unwrap();
    let store = Arc::new(Store::open(dir.path()).unwrap());
    let e = Arc::new(engine());
    for i in 0..THREADS {
        put(&e, &stream(i), &RawStreamConfig::default());
    }
    let rounds = Arc::new(AtomicUsize::new(0));
    let answered = Arc::new(AtomicUsize::new(0));
    let gc = {
        let (rounds, answered) = (rounds.clone(), answered.clone());
        GroupCommitter::spawn_with_observer(
            store.clone(),
            e.clone(),
            Box::new(move |r: &RoundReport<'_>| {
                // Counted only when it succeeded (a panic here would be caught).
                if r.outcome.is_ok() {
                    rounds.fetch_add(1, Ordering::Relaxed);
                }
                answered.fetch_add(r.waiters, Ordering::Relaxed);
            }),
        )
        .unwrap()
    };
    let acked: Arc<Vec<AtomicU64>> = Arc::new((0..THREADS).map(|_| AtomicU64::new(0)).collect());
    let done = Arc::new(AtomicBool::new(false));

    // A reader checking, while the writers run, that whatever was acknowledged
    // before it looked is in the database.
    let checker = {
        let (store, acked, done) = (store.clone(), acked.clone(), done.clone());
        std::thread::spawn(move || {
            let mut checks = 0;
            while !done.load(Ordering::Acquire) || checks == 0 {
                let before: Vec<u64> = acked.iter().map(|a| a.load(Ordering::Acquire)).collect();
                let on_disk = store.load_all().unwrap();
                for (i, min) in before.iter().enumerate() {
                    let n = on_disk
                        .iter()
                        .find(|s| s.id == stream(i))
                        .map_or(0, |s| s.counters.accepted);
                    assert!(n >= *min, "{}: {n} on disk < {min} acknowledged", stream(i));
                }
                checks += 1;
            }
            checks
        })
    };

    std::thread::scope(|sc| {
        for i in 0..THREADS {
            let (e, gc, acked) = (&e, &gc, &acked);
            sc.spawn(move || {
                let id = stream(i);
                for b in 0..BATCHES {
                    e.ingest(&id, &batch(b * BATCH, BATCH)).unwrap();
                    gc.commit().unwrap();
                    acked[i].store((b + 1) * BATCH, Ordering::Release);
                }
                // One more batch, never committed: it may or may not be on disk.
                e.ingest(&id, &batch(BATCHES * BATCH, BATCH)).unwrap();
            });
        }
    });
    done.store(true, Ordering::Release);
    assert!(checker.join().unwrap() > 0);

    // Stop without the final flush (joining the leader, so every observer
    // call has happened), close, reopen: everything acknowledged is there;
    // the uncommitted last batch may be.
    drop(gc);
    let total = THREADS * BATCHES as usize;
    assert_eq!(answered.load(Ordering::Relaxed), total);
    let rounds = rounds.load(Ordering::Relaxed);
    assert!((1..=total).contains(&rounds), "{rounds} rounds");
    println!("{total} commits in {rounds} rounds");
    drop(store);
    let back = Store::open(dir.path()).unwrap().load_all().unwrap();
    assert_eq!(back.len(), THREADS);
    for (i, s) in back.iter().enumerate() {
        assert_eq!(s.id, stream(i));
        let n = s.counters.accepted;
        let min = acked[i].load(Ordering::Relaxed);
        assert!(n == min || n == min + BATCH, "{}: {n} vs {min}", s.id);
        check_consistent(s);
    }
}

/// Requests queued while a round is in progress are all answered by the next
/// round, in one transaction.
#[test]
fn requests_during_a_round_share_the_next_one() {
    let dir = tempfile::tempdir().unwrap();
    let store = Arc::new(Store::open(dir.path()).unwrap());
    let e = Arc::new(engine());
    put(&e, "a", &RawStreamConfig::default());
    // The observer reports every round's size, and holds the leader in
    // round 1 until released.
    let (rounds_tx, rounds_rx) = mpsc::channel::<usize>();
    let (release_tx, release_rx) = mpsc::channel::<()>();
    let (rounds_tx, release_rx) = (Mutex::new(rounds_tx), Mutex::new(release_rx));
    let mut first = true;
    let gc = GroupCommitter::spawn_with_observer(
        store.clone(),
        e.clone(),
        Box::new(move |r: &RoundReport<'_>| {
            rounds_tx.lock().unwrap().send(r.waiters).unwrap();
            if std::mem::take(&mut first) {
                release_rx.lock().unwrap().recv().unwrap();
            }
        }),
    )
    .unwrap();
    e.ingest("a", &batch(0, 1)).unwrap();
    gc.commit().unwrap();
    // The leader is now held in round 1's observer; queue ten requests.
    assert_eq!(rounds_rx.recv().unwrap(), 1);
    e.ingest("a", &batch(1, 1)).unwrap();
    let (tx, rx) = mpsc::channel();
    for _ in 0..10 {
        let tx = tx.clone();
        gc.commit_with(Box::new(move |r| {
            tx.send(r.is_ok()).unwrap();
        }));
    }
    release_tx.send(()).unwrap();
    for _ in 0..10 {
        assert!(rx.recv().unwrap());
    }
    assert_eq!(rounds_rx.recv().unwrap(), 10);
    assert_eq!(store.load_all().unwrap()[0].counters.accepted, 2);
}

fn committer(dir: &std::path::Path) -> (Arc<Store>, Arc<Engine>, GroupCommitter) {
    let store = Arc::new(Store::open(dir).unwrap());
    let e = Arc::new(engine());
    let gc = GroupCommitter::spawn(store.clone(), e.clone()).unwrap();
    (store, e, gc)
}

#[test]
fn shutdown_flushes_what_is_left_and_deletes_are_committed() {
    let dir = tempfile::tempdir().unwrap();
    let (store, e, gc) = committer(dir.path());
    put(&e, "kept", &RawStreamConfig::default());
    put(&e, "gone", &RawStreamConfig::default());
    gc.commit().unwrap();
    assert_eq!(store.load_all().unwrap().len(), 2);
    e.delete("gone").unwrap();
    // Committing a deleted stream commits its delete.
    gc.commit().unwrap();
    assert_eq!(store.load_all().unwrap().len(), 1);
    e.ingest("kept", &batch(0, 3)).unwrap();
    let r = gc.shutdown().unwrap();
    assert_eq!(r.written.streams, 1);
    assert_eq!(store.load_all().unwrap()[0].counters.accepted, 3);
}
