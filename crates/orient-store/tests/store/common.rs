//! Helpers shared by the store's integration tests and the system test
//! `store_crash` (which includes this file): engines, stream configs,
//! deterministic sample batches and the consistency check of a snapshot.

use orient_engine::{
    Engine, EngineConfig, EstimatorKind, GyroFrame, Integrator, RateSample, RawBody,
    RawStreamConfig, Sample, StreamId, StreamSnapshot,
};

/// Sample spacing of the generated batches, ns (100 Hz).
pub const DT_NS: u64 = 10_000_000;

/// An engine with default limits and no sinks.
pub fn engine() -> Engine {
    Engine::new(EngineConfig::default(), Vec::new())
}

/// Creates (or replaces) `id` with `raw`.
pub fn put(e: &Engine, id: &str, raw: &RawStreamConfig) {
    e.put(&StreamId::parse(id).expect("valid id"), raw)
        .expect("valid config");
}

/// Every integrator × frame, with a short history (so trimming happens) and a
/// short max gap (so gaps happen), a tilted start and a non-trivial body.
pub fn all_configs() -> Vec<(String, RawStreamConfig)> {
    let mut v = Vec::new();
    for integrator in [Integrator::Euler, Integrator::Exp, Integrator::Coning] {
        for frame in [GyroFrame::Body, GyroFrame::World] {
            v.push((
                format!("{integrator:?}-{frame:?}").to_lowercase(),
                RawStreamConfig {
                    initial_attitude: Some([0.1, -0.2, 0.3, 0.9]),
                    gyro_frame: Some(frame),
                    integrator: Some(integrator),
                    max_rate: Some(50.0),
                    max_gap_s: Some(0.05),
                    history_s: Some(0.25),
                    body: Some(RawBody {
                        mass: Some(2.5),
                        point: Some([0.1, 0.2, -0.3]),
                        point_velocity: Some([1.0, 0.0, -0.5]),
                    }),
                    ..Default::default()
                },
            ));
        }
    }
    // v1.1: an imu stream that takes its start from its sensors, and a marg
    // stream with a configured bias and every estimation default overridden.
    v.push((
        "imu-from-sensors".into(),
        RawStreamConfig {
            estimator: Some(EstimatorKind::Imu),
            max_gap_s: Some(0.05),
            history_s: Some(0.25),
            ..Default::default()
        },
    ));
    v.push((
        "marg-biased".into(),
        RawStreamConfig {
            estimator: Some(EstimatorKind::Marg),
            initial_attitude: Some([0.1, -0.2, 0.3, 0.9]),
            gyro_bias: Some([0.01, -0.02, 0.005]),
            estimate_bias: Some(false),
            rate_sample: Some(RateSample::Instant),
            max_gap_s: Some(0.05),
            history_s: Some(0.25),
            ..Default::default()
        },
    ));
    v
}

/// `n` samples starting after sample number `from` (1-based times
/// `k · DT_NS`), with a rate whose axis moves, so that every integrator's
/// state (including the coning knots) matters.
pub fn batch(from: u64, n: u64) -> Vec<Sample> {
    (from + 1..=from + n)
        .map(|k| {
            let x = k as f64;
            Sample::gyro(
                k * DT_NS,
                [
                    0.8 * (0.13 * x).sin(),
                    0.5 * (0.07 * x).cos(),
                    0.3 + 0.01 * (x % 17.0),
                ],
            )
        })
        .collect()
}

/// Checks the invariants a snapshot of a stream fed by [`batch`] (from 0,
/// without gaps) must hold: its newest history entry is the propagator's last
/// knot and is sample number `accepted`.
pub fn check_consistent(s: &StreamSnapshot) {
    let len = usize::from(s.estimator.propagator.len);
    match (s.history.last(), len) {
        (None, 0) => assert_eq!(s.counters.accepted, 0, "{}", s.id),
        (Some(h), 1..=3) => {
            let knot = s.estimator.propagator.knots[len - 1];
            assert_eq!(h.t_ns, knot.t_ns, "{}: history vs propagator", s.id);
            assert_eq!(h.t_ns, s.counters.accepted * DT_NS, "{}: accepted", s.id);
            assert_eq!(h.q, s.estimator.propagator.q, "{}: attitude", s.id);
        }
        (h, len) => panic!("{}: history {h:?} with {len} knots", s.id),
    }
    assert!(s.history.len() as u64 <= s.counters.accepted, "{}", s.id);
}
