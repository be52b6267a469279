//! Engine ingest throughput: 1,000-sample batches round-robin into 10,000
//! streams, on one thread and on two threads (each owning half the streams).
//! Samples are at 1 kHz with `history_s = 1`, so every stream keeps ~1,000
//! history entries (≈ 640 MB for all 10,000) — the steady state of a fleet,
//! reached by four untimed batches per stream before measuring.
//! A third case feeds 10,000 `marg` streams gyro+acc+mag samples of a body
//! turning once a second about a tilted axis (gravity and a field seen in the
//! body frame), on one thread: the estimator's cost next to the gyro case.
//! Run: `cargo bench -p orient-engine --bench ingest`.

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use orient_engine::{Engine, EngineConfig, EstimatorKind, RawStreamConfig, Sample, StreamId};
use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

const STREAMS: usize = 10_000;
const BATCH: usize = 1_000;
const DT_NS: u64 = 1_000_000;

struct Fleet {
    engine: Arc<Engine>,
    ids: Vec<String>,
    /// Next batch's first sample time, per stream.
    next_t: Vec<u64>,
}

/// `STREAMS` streams of `raw` (with `history_s = 1`), warmed with `template`.
fn fleet(raw: RawStreamConfig, template: fn() -> Vec<Sample>) -> Fleet {
    let engine = Arc::new(Engine::new(EngineConfig::default(), Vec::new()));
    let ids: Vec<String> = (0..STREAMS).map(|i| format!("robot-{i:05}")).collect();
    let raw = RawStreamConfig {
        history_s: Some(1.0),
        ..raw
    };
    for id in &ids {
        engine
            .put(&StreamId::parse(id).expect("valid id"), &raw)
            .expect("create");
    }
    let mut f = Fleet {
        engine,
        ids,
        next_t: vec![0; STREAMS],
    };
    // Steady state before measuring (so the timed loop measures ingest, not
    // page faults of first-time allocation): two batches per stream fill each
    // history ring to its 1 s, which grows its capacity to 2 s; two more let
    // the ring's head pass over all of that capacity, so every page of it has
    // been touched (with two, a third of a 25 s run still faulted pages in:
    // `clear_page_erms` under `History::push`, 3.5 % of a `marg` profile).
    let mut buf = template();
    let mut cursor = 0;
    let ids = f.ids.clone();
    run(
        &f.engine,
        &ids,
        &mut f.next_t,
        &mut buf,
        4 * STREAMS as u64,
        &mut cursor,
    );
    f
}

/// Ingests `n` batches into the streams `range` (round-robin), reusing `buf`.
fn run(
    f: &Engine,
    ids: &[String],
    next_t: &mut [u64],
    buf: &mut [Sample],
    n: u64,
    cursor: &mut usize,
) {
    for _ in 0..n {
        let i = *cursor % ids.len();
        *cursor += 1;
        let t0 = next_t[i];
        for (k, s) in buf.iter_mut().enumerate() {
            s.t_ns = t0 + k as u64 * DT_NS;
        }
        next_t[i] = t0 + BATCH as u64 * DT_NS;
        black_box(f.ingest(&ids[i], buf).expect("valid batch"));
    }
}

fn template() -> Vec<Sample> {
    (0..BATCH)
        .map(|k| {
            let s = k as f64 * 1e-3;
            Sample::gyro(0, [0.3 * (2.0 * s).sin(), 0.2 * (3.0 * s).cos(), 0.5])
        })
        .collect()
}

/// One turn per second (2π rad/s) about the unit axis `AXIS`, so a 1 s batch
/// ends where the next begins; gravity and the field are fixed in the world.
const AXIS: [f64; 3] = [0.577_350_269_189_625_8; 3];
const GRAVITY: [f64; 3] = [0.0, 0.0, 9.81];
const FIELD: [f64; 3] = [0.2, 0.0, -0.4];

/// `v` rotated by `angle` about `AXIS` (Rodrigues).
fn turn(v: [f64; 3], angle: f64) -> [f64; 3] {
    let u = AXIS;
    let (s, c) = angle.sin_cos();
    let cross = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    std::array::from_fn(|i| v[i] * c + cross[i] * s + u[i] * dot * (1.0 - c))
}

/// Gyro+acc+mag samples of the turning body: the world vectors seen in the
/// body frame are the world ones turned back by the angle so far.
fn marg_template() -> Vec<Sample> {
    let w = std::f64::consts::TAU;
    (0..BATCH)
        .map(|k| {
            let angle = -w * k as f64 * 1e-3;
            Sample {
                t_ns: 0,
                gyro: AXIS.map(|a| a * w),
                acc: Some(turn(GRAVITY, angle)),
                mag: Some(turn(FIELD, angle)),
            }
        })
        .collect()
}

/// One thread feeding `f`'s streams round-robin with `template`'s samples.
fn one_thread(
    g: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    f: &mut Fleet,
    template: fn() -> Vec<Sample>,
) {
    let mut buf = template();
    let mut cursor = 0;
    g.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            run(
                &f.engine,
                &f.ids,
                &mut f.next_t,
                &mut buf,
                iters,
                &mut cursor,
            );
            start.elapsed()
        })
    });
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("engine_ingest");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.sample_size(20)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(2));

    let mut f = fleet(RawStreamConfig::default(), template);
    one_thread(
        &mut g,
        "1000-sample batches, 10000 streams, 1 thread",
        &mut f,
        template,
    );

    // Two threads, each owning half the streams: no shared stream, so only the
    // registry's shard locks are shared. Time = wall time for 2 × iters / 2
    // batches, reported per batch.
    let half = STREAMS / 2;
    let (ids_a, ids_b) = f.ids.split_at(half);
    let (ids_a, ids_b) = (ids_a.to_vec(), ids_b.to_vec());
    let (mut ta, mut tb) = {
        let (a, b) = f.next_t.split_at(half);
        (a.to_vec(), b.to_vec())
    };
    let (mut ca, mut cb) = (0usize, 0usize);
    g.bench_function("1000-sample batches, 10000 streams, 2 threads", |b| {
        b.iter_custom(|iters| {
            let per = iters.div_ceil(2);
            let engine = &f.engine;
            let start = Instant::now();
            std::thread::scope(|s| {
                s.spawn(|| {
                    let mut buf = template();
                    run(engine, &ids_a, &mut ta, &mut buf, per, &mut ca);
                });
                s.spawn(|| {
                    let mut buf = template();
                    run(engine, &ids_b, &mut tb, &mut buf, per, &mut cb);
                });
            });
            start.elapsed().mul_f64(iters as f64 / (2 * per) as f64)
        })
    });
    drop(f);

    let marg = RawStreamConfig {
        estimator: Some(EstimatorKind::Marg),
        ..Default::default()
    };
    let mut m = fleet(marg, marg_template);
    one_thread(
        &mut g,
        "marg, 1000-sample batches, 10000 streams, 1 thread",
        &mut m,
        marg_template,
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
