//! The engine against the contract's stream semantics: atomic batches, the
//! first-sample rule, gaps, history queries, replace/delete/patch, snapshots,
//! sinks, and batch-splitting invariance (property test).

use orient_engine::{
    Batch, Engine, EngineConfig, GyroFrame, IngestError, Integrator, PutOutcome, RawBody,
    RawStreamConfig, RejectReason, Sample, Sink, StreamId, StreamSnapshot, Update,
};
#[path = "ingest/estimation.rs"]
mod estimation;

use parking_lot::Mutex;
use proptest::prelude::*;
use std::sync::Arc;

fn id(s: &str) -> StreamId {
    StreamId::parse(s).unwrap()
}

fn engine() -> Engine {
    Engine::new(EngineConfig::default(), Vec::new())
}

fn ramp(n: usize, t0: u64, dt: u64) -> Vec<Sample> {
    (0..n)
        .map(|k| {
            let t = t0 + k as u64 * dt;
            let s = t as f64 * 1e-9;
            Sample::gyro(t, [0.3 * s.sin(), -0.2, 0.5 + 0.1 * s])
        })
        .collect()
}

/// The state that a rejected batch must not change: everything but the
/// rejection counters.
fn state(e: &Engine, s: &str) -> StreamSnapshot {
    let mut snap = e.snapshot(s).unwrap();
    snap.counters.rejected = Default::default();
    snap
}

#[test]
fn create_replace_delete() {
    let e = engine();
    let (v, how) = e.put(&id("a"), &RawStreamConfig::default()).unwrap();
    assert_eq!(how, PutOutcome::Created);
    assert_eq!(v.config.integrator, Integrator::Coning);
    e.ingest("a", &ramp(10, 0, 1_000_000)).unwrap();
    let (v2, how) = e
        .put(
            &id("a"),
            &RawStreamConfig {
                integrator: Some(Integrator::Exp),
                ..Default::default()
            },
        )
        .unwrap();
    assert_eq!(how, PutOutcome::Replaced);
    assert_eq!(v2.shm_key, v.shm_key, "shm_key is stable across replace");
    assert_eq!(v2.counters.accepted, 0, "replace resets");
    assert_eq!(e.attitude("a").unwrap().t_ns, None);
    assert_eq!(e.len(), 1);
    e.delete("a").unwrap();
    assert!(e.delete("a").is_err());
    assert!(e.ingest("a", &ramp(1, 0, 1)).is_err());
    assert!(e.is_empty());
    // The key is a pure function of the id, so it comes back the same.
    let (v3, _) = e.put(&id("a"), &RawStreamConfig::default()).unwrap();
    assert_eq!(v3.shm_key, v.shm_key);
}

#[test]
fn max_streams_is_enforced() {
    let e = Engine::new(
        EngineConfig {
            max_streams: 2,
            ..Default::default()
        },
        Vec::new(),
    );
    e.put(&id("a"), &RawStreamConfig::default()).unwrap();
    e.put(&id("b"), &RawStreamConfig::default()).unwrap();
    assert!(e.put(&id("c"), &RawStreamConfig::default()).is_err());
    // Replacing an existing one is still fine.
    assert!(e.put(&id("a"), &RawStreamConfig::default()).is_ok());
}

#[test]
fn first_sample_sets_clock_only() {
    let e = engine();
    let q0 = [0.0, 0.0, 0.38268343236508984, 0.9238795325112867];
    e.put(
        &id("s"),
        &RawStreamConfig {
            initial_attitude: Some(q0),
            ..Default::default()
        },
    )
    .unwrap();
    let ok = e.ingest("s", &[Sample::gyro(42, [1.0, 2.0, 3.0])]).unwrap();
    assert_eq!(ok.t_ns, Some(42));
    assert_eq!(orient_core::quat::to_xyzw(&ok.attitude), q0);
    let a = e.attitude("s").unwrap();
    assert_eq!(a.samples, 1);
    assert_eq!(a.body_rate, orient_core::Vec3::new(1.0, 2.0, 3.0));
    assert_eq!(a.body_angular_acceleration, orient_core::Vec3::zeros());
}

#[test]
fn rejected_batches_change_nothing() {
    let e = engine();
    e.put(
        &id("s"),
        &RawStreamConfig {
            max_rate: Some(10.0),
            ..Default::default()
        },
    )
    .unwrap();
    e.ingest("s", &ramp(20, 1_000, 1_000_000)).unwrap();
    let before = state(&e, "s");
    let last =
        before.estimator.propagator.knots[usize::from(before.estimator.propagator.len) - 1].t_ns;
    let mut good = ramp(5, last + 1_000_000, 1_000_000);
    let cases: Vec<(Vec<Sample>, RejectReason, usize)> = {
        let mut v = Vec::new();
        let mut b = good.clone();
        b[3].t_ns = b[2].t_ns; // duplicate time inside the batch
        v.push((b, RejectReason::OutOfOrder, 3));
        let mut b = good.clone();
        b[0].t_ns = last; // not after the last accepted
        v.push((b, RejectReason::OutOfOrder, 0));
        let mut b = good.clone();
        b[4].gyro[1] = f64::NAN;
        v.push((b, RejectReason::NonFinite, 4));
        let mut b = good.clone();
        b[2].gyro[0] = f64::INFINITY;
        v.push((b, RejectReason::NonFinite, 2));
        let mut b = good.clone();
        b[1].gyro = [6.0, 6.0, 6.0]; // |ω| = 10.39 > 10
        v.push((b, RejectReason::RateLimit, 1));
        v
    };
    for (batch, reason, index) in cases {
        let err = e.ingest("s", &batch).unwrap_err();
        assert_eq!(err.reason(), Some(reason), "{err}");
        let got_index = match err {
            IngestError::OutOfOrder { index, .. }
            | IngestError::NonFinite { index, .. }
            | IngestError::RateLimit { index, .. } => index,
            other => panic!("unexpected {other:?}"),
        };
        assert_eq!(got_index, index);
        assert_eq!(state(&e, "s"), before, "state changed after {reason:?}");
    }
    let c = e.view("s").unwrap().counters;
    assert_eq!(c.rejected[0], 10, "two out-of-order batches of 5");
    assert_eq!(c.rejected[1], 10);
    assert_eq!(c.rejected[2], 5);
    // Exactly at the limit is allowed.
    good[0].gyro = [10.0, 0.0, 0.0];
    e.ingest("s", &good).unwrap();
}

#[test]
fn oversized_batch_is_rejected() {
    let e = Engine::new(
        EngineConfig {
            max_batch: 10,
            ..Default::default()
        },
        Vec::new(),
    );
    e.put(&id("s"), &RawStreamConfig::default()).unwrap();
    let err = e.ingest("s", &ramp(11, 0, 1)).unwrap_err();
    assert_eq!(err, IngestError::TooLarge { len: 11, max: 10 });
    assert_eq!(e.attitude("s").unwrap().samples, 0);
}

#[test]
fn gaps_hold_the_attitude_and_are_counted() {
    let e = engine();
    e.put(
        &id("g"),
        &RawStreamConfig {
            max_gap_s: Some(0.5),
            ..Default::default()
        },
    )
    .unwrap();
    let w = [0.0, 0.0, 1.0];
    e.ingest("g", &[Sample::gyro(0, w), Sample::gyro(100_000_000, w)])
        .unwrap();
    let held = e.attitude("g").unwrap().attitude;
    let ok = e.ingest("g", &[Sample::gyro(700_000_000, w)]).unwrap();
    assert_eq!(ok.gaps, 1);
    assert_eq!(ok.attitude, held);
    // The clock restarted at 0.7 s: the next 0.1 s integrates again.
    let ok = e.ingest("g", &[Sample::gyro(800_000_000, w)]).unwrap();
    let turned = orient_core::rotation::angle_between(&held, &ok.attitude);
    assert!((turned - 0.1).abs() < 1e-12, "{turned}");
    assert_eq!(e.view("g").unwrap().counters.gaps, 1);
}

#[test]
fn history_queries() {
    let e = engine();
    e.put(
        &id("h"),
        &RawStreamConfig {
            history_s: Some(1.0),
            ..Default::default()
        },
    )
    .unwrap();
    let w = [0.0, 0.0, 1.0];
    let batch: Vec<Sample> = (0..=300).map(|k| Sample::gyro(k * 10_000_000, w)).collect();
    e.ingest("h", &batch).unwrap();
    // Exact at a sample time: the stored attitude (2.5 s → 2.5 rad about z).
    let at = e.attitude_at("h", 2_500_000_000).unwrap();
    let yaw = orient_core::rotation::to_euler(&at.attitude).yaw;
    assert!((yaw - 2.5).abs() < 1e-12, "{yaw}");
    assert_eq!(at.samples, 251);
    // Between samples: slerp, exact here because the rate is constant.
    let at = e.attitude_at("h", 2_503_000_000).unwrap();
    let yaw = orient_core::rotation::to_euler(&at.attitude).yaw;
    assert!((yaw - 2.503).abs() < 1e-12, "{yaw}");
    // The newest sample.
    assert_eq!(
        e.attitude_at("h", 3_000_000_000).unwrap().attitude,
        e.attitude("h").unwrap().attitude
    );
    // Outside the kept second: typed error with the range.
    match e.attitude_at("h", 1_000_000_000) {
        Err(orient_engine::HistoryError::OutOfRange {
            oldest_t_ns,
            newest_t_ns,
            ..
        }) => {
            assert_eq!(oldest_t_ns, 2_000_000_000);
            assert_eq!(newest_t_ns, 3_000_000_000);
        }
        other => panic!("{other:?}"),
    }
    assert!(e.attitude_at("h", 3_000_000_001).is_err());
    // history_s = 1 exactly covers [newest − 1 s, newest].
    assert!(e.attitude_at("h", 2_000_000_000).is_ok());
}

#[test]
fn patch_body_keeps_attitude() {
    let e = engine();
    e.put(&id("p"), &RawStreamConfig::default()).unwrap();
    e.ingest("p", &ramp(10, 0, 1_000_000)).unwrap();
    let before = e.attitude("p").unwrap();
    let v = e
        .patch_body(
            "p",
            &RawBody {
                mass: Some(2.5),
                point: Some([1.0, 0.0, 0.0]),
                point_velocity: None,
            },
        )
        .unwrap();
    assert_eq!(v.config.body.mass_kg, 2.5);
    let after = e.attitude("p").unwrap();
    assert_eq!(after.attitude, before.attitude);
    assert_eq!(after.samples, before.samples);
    assert!(
        e.patch_body(
            "p",
            &RawBody {
                mass: Some(-1.0),
                ..Default::default()
            }
        )
        .is_err()
    );
    assert_eq!(
        e.view("p").unwrap().config.body.mass_kg,
        2.5,
        "bad patch changes nothing"
    );
}

#[test]
fn snapshot_restore_continues_identically() {
    for integrator in [Integrator::Euler, Integrator::Exp, Integrator::Coning] {
        for frame in [GyroFrame::Body, GyroFrame::World] {
            let raw = RawStreamConfig {
                integrator: Some(integrator),
                gyro_frame: Some(frame),
                ..Default::default()
            };
            let a = engine();
            a.put(&id("x"), &raw).unwrap();
            let all = ramp(200, 5, 3_000_000);
            a.ingest("x", &all[..120]).unwrap();
            let b = engine();
            b.restore(a.snapshot("x").unwrap());
            assert!(b.take_dirty().is_empty(), "restored streams are clean");
            a.ingest("x", &all[120..]).unwrap();
            b.ingest("x", &all[120..]).unwrap();
            assert_eq!(
                a.snapshot("x").unwrap(),
                b.snapshot("x").unwrap(),
                "{integrator:?} {frame:?}"
            );
        }
    }
}

#[test]
fn dirty_tracking() {
    let e = engine();
    e.put(&id("a"), &RawStreamConfig::default()).unwrap();
    e.put(&id("b"), &RawStreamConfig::default()).unwrap();
    assert_eq!(e.take_dirty().len(), 2);
    assert!(e.take_dirty().is_empty());
    e.ingest("b", &ramp(3, 0, 1)).unwrap();
    let d = e.take_dirty();
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].id, "b");
    e.delete("a").unwrap();
    assert_eq!(e.take_deleted(), vec!["a".to_string()]);
    assert!(e.take_deleted().is_empty());
}

#[test]
fn epoch_changes_on_create_and_replace_only_and_survives_restore() {
    let e = engine();
    let epoch = |e: &Engine, s: &str| e.snapshot(s).unwrap().epoch;
    e.put(&id("a"), &RawStreamConfig::default()).unwrap();
    e.put(&id("b"), &RawStreamConfig::default()).unwrap();
    let (a0, b0) = (epoch(&e, "a"), epoch(&e, "b"));
    assert_ne!(a0, b0);
    // Ingest (accepted or rejected) and patch keep the epoch.
    e.ingest("a", &ramp(5, 0, 1_000_000)).unwrap();
    assert!(e.ingest("a", &ramp(1, 0, 1)).is_err());
    e.patch_body(
        "a",
        &RawBody {
            mass: Some(3.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(epoch(&e, "a"), a0);
    // A replace takes a new one, as does a delete and re-create.
    e.put(&id("a"), &RawStreamConfig::default()).unwrap();
    let a1 = epoch(&e, "a");
    assert!(a1 != a0 && a1 != b0, "{a0} {b0} {a1}");
    e.delete("b").unwrap();
    e.put(&id("b"), &RawStreamConfig::default()).unwrap();
    let b1 = epoch(&e, "b");
    assert!(![a0, b0, a1].contains(&b1), "{b1}");

    // A restore keeps the snapshot's epoch, and a fresh engine that restored
    // it never hands out an epoch it already holds (so a replace after a
    // restart still changes the epoch).
    let mut snap = e.snapshot("a").unwrap();
    snap.epoch = 1000;
    let f = engine();
    f.restore(snap);
    assert_eq!(epoch(&f, "a"), 1000);
    f.put(&id("c"), &RawStreamConfig::default()).unwrap();
    assert!(epoch(&f, "c") > 1000);
    f.put(&id("a"), &RawStreamConfig::default()).unwrap();
    assert!(epoch(&f, "a") > epoch(&f, "c"));
}

#[derive(Default)]
struct Recorder(Mutex<Vec<(String, Option<u64>, u64)>>);
impl Sink for Recorder {
    fn on_update(&self, u: &Update<'_>) {
        self.0
            .lock()
            .push((u.id.to_string(), u.view.t_ns, u.view.samples));
    }
}

#[test]
fn sinks_see_each_accepted_batch_once() {
    let rec = Arc::new(Recorder::default());
    let e = Engine::new(EngineConfig::default(), vec![rec.clone() as Arc<dyn Sink>]);
    e.put(&id("s"), &RawStreamConfig::default()).unwrap();
    e.ingest("s", &ramp(5, 0, 10)).unwrap();
    let _ = e.ingest("s", &ramp(5, 0, 10)); // rejected: not after
    e.ingest("s", &ramp(5, 1000, 10)).unwrap();
    let got = rec.0.lock().clone();
    assert_eq!(
        got,
        vec![("s".into(), Some(40), 5), ("s".into(), Some(1040), 10)]
    );
}

/// What each accepted batch brought a sink: its sample count and encoding.
#[derive(Default)]
struct Batches(Mutex<Vec<(usize, Option<Vec<u8>>)>>);
impl Sink for Batches {
    fn on_update(&self, _u: &Update<'_>) {}
    fn on_samples(&self, _u: &Update<'_>, b: &Batch<'_>) {
        self.0
            .lock()
            .push((b.samples.len(), b.encoded.map(<[u8]>::to_vec)));
    }
}

#[test]
fn sinks_get_a_batch_encoding_only_with_the_batch_it_came_with() {
    let rec = Arc::new(Batches::default());
    let e = Engine::new(EngineConfig::default(), vec![rec.clone() as Arc<dyn Sink>]);
    e.put(&id("s"), &RawStreamConfig::default()).unwrap();
    e.ingest_encoded("s", &ramp(2, 0, 10), Some(b"two"))
        .unwrap();
    // Rejected (not after the last sample): no sink hears of it.
    let _ = e.ingest_encoded("s", &ramp(3, 0, 10), Some(b"rejected"));
    e.ingest("s", &ramp(4, 1000, 10)).unwrap();
    // A body patch is an update without a batch.
    e.patch_body("s", &RawBody::default()).unwrap();
    assert_eq!(
        rec.0.lock().clone(),
        vec![(2, Some(b"two".to_vec())), (4, None)]
    );
}

/// The first `t_ns` of each batch, in the order `on_samples` saw them.
#[derive(Default)]
struct Order(Mutex<Vec<u64>>);
impl Sink for Order {
    fn on_update(&self, _u: &Update<'_>) {}
    fn on_samples(&self, _u: &Update<'_>, b: &Batch<'_>) {
        let t = b.samples[0].t_ns;
        // Every other batch takes a while, so a sink called outside the
        // stream's lock would see the next batch (from the other thread)
        // overtake it.
        if t / 1000 % 2 == 1 {
            std::thread::sleep(std::time::Duration::from_micros(50));
        }
        self.0.lock().push(t);
    }
}

#[test]
fn one_streams_batches_reach_on_samples_in_the_order_applied_from_any_thread() {
    // Two threads take turns at batch numbers from one counter and ingest
    // them into one stream: some arrive after a later one and are refused,
    // the rest are applied in time order, and a recording sink must see them
    // in that order (it is called under the stream's lock).
    let order = Arc::new(Order::default());
    let e = Engine::new(
        EngineConfig::default(),
        vec![order.clone() as Arc<dyn Sink>],
    );
    e.put(&id("s"), &RawStreamConfig::default()).unwrap();
    let next = std::sync::atomic::AtomicU64::new(0);
    let accepted = std::sync::atomic::AtomicU64::new(0);
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if k >= 2000 {
                        break;
                    }
                    if e.ingest("s", &ramp(4, k * 1000, 10)).is_ok() {
                        accepted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let seen = order.0.lock().clone();
    assert_eq!(
        seen.len() as u64,
        accepted.load(std::sync::atomic::Ordering::Relaxed)
    );
    assert!(
        seen.windows(2).all(|w| w[0] < w[1]),
        "batches out of order: {:?}",
        seen.windows(2).find(|w| w[0] >= w[1])
    );
}

/// What each update says of the stream's incarnation and configuration.
#[derive(Default)]
struct Incarnations(Mutex<Vec<(u64, Integrator, f64)>>);
impl Sink for Incarnations {
    fn on_update(&self, u: &Update<'_>) {
        self.0
            .lock()
            .push((u.epoch, u.config.integrator, u.config.body.mass_kg));
    }
}

#[test]
fn every_update_carries_the_epoch_and_config_of_its_incarnation() {
    let inc = Arc::new(Incarnations::default());
    let e = Engine::new(EngineConfig::default(), vec![inc.clone() as Arc<dyn Sink>]);
    e.put(&id("s"), &RawStreamConfig::default()).unwrap();
    let first = e.snapshot("s").unwrap().epoch;
    e.ingest("s", &ramp(3, 0, 10)).unwrap();
    let mass = RawBody {
        mass: Some(2.5),
        ..Default::default()
    };
    e.patch_body("s", &mass).unwrap();
    let exp = RawStreamConfig {
        integrator: Some(Integrator::Exp),
        ..Default::default()
    };
    e.put(&id("s"), &exp).unwrap();
    let second = e.snapshot("s").unwrap().epoch;
    e.ingest("s", &ramp(3, 0, 10)).unwrap();
    assert_ne!(first, second);
    assert_eq!(
        inc.0.lock().clone(),
        vec![
            (first, Integrator::Coning, 1.0),
            (first, Integrator::Coning, 2.5),
            (second, Integrator::Exp, 1.0),
            (second, Integrator::Exp, 1.0),
        ]
    );
}

#[test]
fn ids_are_kept_sorted_and_paged() {
    let e = engine();
    for s in ["m", "b", "z", "a2", "a1", "k"] {
        e.put(&id(s), &RawStreamConfig::default()).unwrap();
    }
    e.delete("k").unwrap();
    let all: Vec<String> = e.ids().iter().map(|s| s.to_string()).collect();
    assert_eq!(all, ["a1", "a2", "b", "m", "z"]);
    let page = e.ids_page(|_| true, 1, 2);
    assert_eq!((page.total, page.matched), (5, 5));
    assert_eq!(page.ids, vec![Arc::<str>::from("a2"), Arc::from("b")]);
    let page = e.ids_page(|s| s.starts_with('a') || s == "z", 2, 10);
    assert_eq!((page.total, page.matched), (5, 3));
    assert_eq!(page.ids, vec![Arc::<str>::from("z")]);
    assert!(e.ids_page(|_| true, 9, 10).ids.is_empty());
    // A restore of an id that exists does not list it twice.
    e.restore(e.snapshot("b").unwrap());
    assert_eq!(e.ids().len(), 5);
    assert_eq!(e.len(), 5);
}

#[test]
fn shm_key_lookup() {
    let e = engine();
    let (v, _) = e.put(&id("k"), &RawStreamConfig::default()).unwrap();
    assert_eq!(e.id_for_key(v.shm_key).as_deref(), Some("k"));
    e.ingest_by_key(v.shm_key, &ramp(3, 0, 1)).unwrap();
    assert_eq!(e.attitude("k").unwrap().samples, 3);
    assert!(matches!(
        e.ingest_by_key(v.shm_key ^ 1, &ramp(3, 10, 1)),
        Err(IngestError::NotFound(_))
    ));
}

#[test]
fn readers_never_see_half_a_batch() {
    // Writers apply 100-sample batches at a constant rate; a reader must always
    // see a sample count that is a multiple of 100 and the matching angle.
    let e = Arc::new(engine());
    e.put(&id("c"), &RawStreamConfig::default()).unwrap();
    let w = 1.0;
    let writer = {
        let e = e.clone();
        std::thread::spawn(move || {
            for b in 0..200u64 {
                let batch: Vec<Sample> = (0..100)
                    .map(|k| Sample::gyro((b * 100 + k) * 1_000_000, [0.0, 0.0, w]))
                    .collect();
                e.ingest("c", &batch).unwrap();
            }
        })
    };
    let mut reads = 0;
    while !writer.is_finished() || reads == 0 {
        let a = e.attitude("c").unwrap();
        assert_eq!(a.samples % 100, 0, "half-applied batch seen");
        if a.samples > 0 {
            let expect = (a.samples - 1) as f64 * 1e-3 * w;
            let got = 2.0 * a.attitude.coords.z.atan2(a.attitude.coords.w);
            let diff = (got - expect).rem_euclid(2.0 * std::f64::consts::PI);
            assert!(
                !(1e-9..=2.0 * std::f64::consts::PI - 1e-9).contains(&diff),
                "{got} vs {expect}"
            );
        }
        reads += 1;
    }
    writer.join().unwrap();
    assert_eq!(e.attitude("c").unwrap().samples, 20_000);
}

fn arb_samples() -> impl Strategy<Value = Vec<Sample>> {
    prop::collection::vec(
        (1u64..5_000_000, prop::array::uniform3(-20.0f64..20.0)),
        1..200,
    )
    .prop_map(|v| {
        let mut t = 0u64;
        v.into_iter()
            .map(|(dt, gyro)| {
                t += dt;
                Sample::gyro(t, gyro)
            })
            .collect()
    })
}

proptest! {
    /// Splitting the same samples into batches any way gives the same state.
    #[test]
    fn batch_splitting_is_invisible(samples in arb_samples(), cuts in prop::collection::vec(any::<prop::sample::Index>(), 0..6)) {
        let one = engine();
        let many = engine();
        for e in [&one, &many] {
            e.put(&id("s"), &RawStreamConfig { max_gap_s: Some(0.004), ..Default::default() }).unwrap();
        }
        one.ingest("s", &samples).unwrap();
        let mut idx: Vec<usize> = cuts.iter().map(|i| i.index(samples.len() + 1)).collect();
        idx.push(0);
        idx.push(samples.len());
        idx.sort_unstable();
        for w in idx.windows(2) {
            many.ingest("s", &samples[w[0]..w[1]]).unwrap();
        }
        prop_assert_eq!(one.snapshot("s").unwrap(), many.snapshot("s").unwrap());
    }

    /// A batch with one bad sample anywhere is rejected whole.
    #[test]
    fn one_bad_sample_rejects_the_batch(samples in arb_samples(), at in any::<prop::sample::Index>(), kind in 0u8..3) {
        let e = engine();
        e.put(&id("s"), &RawStreamConfig { max_rate: Some(40.0), ..Default::default() }).unwrap();
        let before = state(&e, "s");
        let mut bad = samples.clone();
        let i = at.index(bad.len());
        match kind {
            0 => bad[i].gyro[i % 3] = f64::NAN,
            1 => bad[i].gyro = [100.0, 0.0, 0.0],
            _ => if i > 0 { bad[i].t_ns = bad[i - 1].t_ns } else { bad[i].gyro[0] = f64::NEG_INFINITY },
        }
        prop_assert!(e.ingest("s", &bad).is_err());
        prop_assert_eq!(state(&e, "s"), before);
    }
}
