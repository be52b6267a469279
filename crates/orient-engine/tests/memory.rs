//! Memory bound: 100,000 idle streams must stay under 200 MiB, and an idle
//! `marg` stream (its estimator state included) under a stated bound (counted by
//! a global allocator that tracks live bytes, so the figure is exact, not RSS).

use orient_engine::{Engine, EngineConfig, EstimatorKind, RawStreamConfig, StreamId};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicIsize, Ordering};

struct Counting;
static LIVE: AtomicIsize = AtomicIsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts bytes.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE.fetch_add(l.size() as isize, Ordering::Relaxed);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size() as isize, Ordering::Relaxed);
        // SAFETY: `p` came from `System.alloc` with this layout.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LIVE.fetch_add(new as isize - l.size() as isize, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// The live-byte counter is global, so the tests measure one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

#[test]
fn hundred_thousand_idle_streams_fit_in_200_mib() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let before = LIVE.load(Ordering::Relaxed);
    let e = Engine::new(EngineConfig::default(), Vec::new());
    for i in 0..100_000 {
        let id = StreamId::parse(&format!("robot-{i:06}.imu")).unwrap();
        e.put(&id, &RawStreamConfig::default()).unwrap();
    }
    let used = (LIVE.load(Ordering::Relaxed) - before) as f64;
    let per_stream = used / 100_000.0;
    println!(
        "100,000 idle streams: {:.1} MiB, {per_stream:.0} B/stream",
        used / 1048576.0
    );
    assert!(used < 200.0 * 1048576.0, "{used} bytes");
    // One stream with a 10 s history at 1 kHz: 10,001 entries of 64 bytes.
    let id = StreamId::parse("busy").unwrap();
    e.put(&id, &RawStreamConfig::default()).unwrap();
    let b0 = LIVE.load(Ordering::Relaxed);
    for k in 0..20u64 {
        let batch: Vec<orient_engine::Sample> = (0..1000)
            .map(|j| orient_engine::Sample::gyro((k * 1000 + j) * 1_000_000, [0.1, 0.2, 0.3]))
            .collect();
        e.ingest("busy", &batch).unwrap();
    }
    let hist = (LIVE.load(Ordering::Relaxed) - b0) as f64;
    println!("10 s of 1 kHz history: {:.0} KiB", hist / 1024.0);
    assert!(
        hist < 2.0 * 10_001.0 * 64.0,
        "{hist} bytes for 10,001 entries"
    );
    drop(e);
    // v1.1: 100,000 idle `marg` streams (the estimator's state is inline in
    // the stream), each after one sample with acc and mag (a started filter).
    let before = LIVE.load(Ordering::Relaxed);
    let e = Engine::new(EngineConfig::default(), Vec::new());
    let marg = RawStreamConfig {
        estimator: Some(orient_engine::EstimatorKind::Marg),
        ..Default::default()
    };
    let first = [orient_engine::Sample {
        t_ns: 1,
        gyro: [0.0; 3],
        acc: Some([0.0, 0.0, 9.81]),
        mag: Some([20.0, 0.0, -40.0]),
    }];
    for i in 0..100_000 {
        let id = StreamId::parse(&format!("robot-{i:06}.marg")).unwrap();
        e.put(&id, &marg).unwrap();
        e.ingest(id.as_str(), &first).unwrap();
    }
    let used = (LIVE.load(Ordering::Relaxed) - before) as f64;
    println!(
        "100,000 idle marg streams (one sample each, history included): {:.1} MiB, {:.0} B/stream",
        used / 1048576.0,
        used / 100_000.0
    );
    assert!(used < 400.0 * 1048576.0, "{used} bytes");
}

#[test]
fn idle_marg_stream_fits_in_its_stated_bound() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let raw = RawStreamConfig {
        estimator: Some(EstimatorKind::Marg),
        ..Default::default()
    };
    let e = Engine::new(EngineConfig::default(), Vec::new());
    let before = LIVE.load(Ordering::Relaxed);
    for i in 0..100_000 {
        let id = StreamId::parse(&format!("robot-{i:06}.marg")).unwrap();
        e.put(&id, &raw).unwrap();
    }
    let per_stream = (LIVE.load(Ordering::Relaxed) - before) as f64 / 100_000.0;
    println!("100,000 idle marg streams: {per_stream:.0} B/stream");
    assert!(per_stream < 1790.0, "{per_stream} B per idle marg stream");
}
