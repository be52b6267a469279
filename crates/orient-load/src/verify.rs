//! Correctness under load: per-stream bookkeeping of what was accepted, the
//! a-priori attitude tolerance of each motion and integrator, and the final
//! comparison of every stream's attitude with the truth.
//!
//! Two comparisons per stream:
//! - **reference**: the harness integrates exactly the samples the daemon
//!   acknowledged with orient-core's `Propagator`, configured as the daemon echoed
//!   the stream's config (initial attitude, `max_gap_s`) but with the integrator
//!   the harness *assumes*. Same code, same inputs, same order: the results agree
//!   bit for bit, so [`REFERENCE_TOLERANCE_RAD`] only has to absorb nothing; any
//!   lost, duplicated, reordered or partially applied sample, or a stream
//!   configured differently from the assumption, shows up here. This is the only
//!   check of a replayed recording.
//! - **closed form** (synthetic motions): the attitude the motion really has,
//!   computed independently of orient-core ([`crate::motion`]), within a tolerance
//!   derived from the integrator's known discretisation error ([`tolerance`]).
//!   This checks the math.

use nalgebra::Vector3;
use orient_core::integrate::{GyroFrame, Propagator, PropagatorConfig};
use orient_wire::json::{Integrator, StreamDescription};
use orient_wire::{Quat, Sample};
use serde::Serialize;

use crate::motion::{Motion, StreamMotion};

/// Daemon vs the harness's own integration of the same samples, rad.
pub const REFERENCE_TOLERANCE_RAD: f64 = 1e-9;

/// Rotation applied to every expectation by `--inject-wrong-truth`, rad (about z).
pub const WRONG_TRUTH_RAD: f64 = 0.01;

/// Interval statistics of the accepted samples, for the tolerance.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StepStats {
    /// Integrated intervals.
    pub steps: u64,
    /// Σ dt², s².
    pub sum_dt2: f64,
    /// Σ ±dt² with the ramp's slope sign at the interval's end, s² (fixed-axis
    /// errors add as signed scalars).
    pub signed_dt2: f64,
    /// Σ dt³, s³.
    pub sum_dt3: f64,
    /// Σ dt⁵, s⁵.
    pub sum_dt5: f64,
    /// Largest interval, s.
    pub max_dt: f64,
    /// Intervals that contain a ramp slope change.
    pub kinks: u64,
    /// Intervals longer than `max_gap_s` (not integrated across by the daemon).
    pub gaps: u64,
}

/// The harness's own account of one stream.
#[derive(Debug)]
pub struct Ledger {
    /// Stream id.
    pub id: String,
    /// The stream's motion.
    pub motion: StreamMotion,
    /// Reference propagator over exactly the acknowledged samples.
    pub reference: Propagator,
    /// Samples acknowledged (200) since the stream was created by the harness.
    pub accepted: u64,
    /// Samples sent, including the deliberately invalid ones.
    pub sent: u64,
    /// Samples rejected (whole batches), including deliberately invalid ones.
    pub rejected: u64,
    /// Newest acknowledged sample time.
    pub last_t_ns: Option<u64>,
    /// Interval statistics.
    pub steps: StepStats,
    /// `max_gap_s` as the daemon echoed it, ns (rounded down, as the daemon does).
    pub max_gap_ns: u64,
    /// Whether the harness created the stream (201) rather than replacing it,
    /// so that the daemon's lifetime counters are the run's.
    pub created: bool,
    /// Bookkeeping failures seen while sending (partial acknowledgements, an
    /// invalid batch accepted, …).
    pub failures: Vec<String>,
}

impl Ledger {
    /// A ledger for a stream the daemon has just (re)created as `desc`.
    pub fn new(
        desc: &StreamDescription,
        created: bool,
        motion: StreamMotion,
        assumed: Integrator,
    ) -> Self {
        let max_gap_ns = (desc.config.max_gap_s * 1e9) as u64;
        // The harness creates gyro streams, which always report their start
        // (only imu/marg streams may start from their sensors).
        let q0 = orient_core::quat::from_xyzw(
            desc.config.initial_attitude.unwrap_or([0.0, 0.0, 0.0, 1.0]),
        );
        let cfg = PropagatorConfig {
            integrator: core_integrator(assumed),
            frame: GyroFrame::Body,
            max_gap_ns,
        };
        Self {
            id: desc.id.clone(),
            motion,
            reference: Propagator::new(q0, cfg),
            accepted: 0,
            sent: 0,
            rejected: 0,
            last_t_ns: None,
            steps: StepStats::default(),
            max_gap_ns,
            created,
            failures: Vec::new(),
        }
    }

    /// Books an acknowledged batch.
    pub fn accept(&mut self, batch: &[Sample]) {
        for &(t, g) in batch {
            if let Some(prev) = self.last_t_ns {
                let dt_ns = t - prev;
                let dt = dt_ns as f64 * 1e-9;
                let s = &mut self.steps;
                if dt_ns > self.max_gap_ns {
                    s.gaps += 1;
                } else {
                    s.steps += 1;
                    s.sum_dt2 += dt * dt;
                    s.sum_dt3 += dt * dt * dt;
                    s.signed_dt2 += self.motion.ramp_slope_sign(t) * dt * dt;
                    s.sum_dt5 += dt.powi(5);
                    s.max_dt = s.max_dt.max(dt);
                    if self.motion.kink_between(prev, t) {
                        s.kinks += 1;
                    }
                }
            }
            if self
                .reference
                .step(t, Vector3::new(g[0], g[1], g[2]))
                .is_err()
            {
                self.failures.push(format!(
                    "acknowledged sample t_ns {t} is not after {:?}",
                    self.last_t_ns
                ));
            }
            self.last_t_ns = Some(t);
        }
        self.accepted += batch.len() as u64;
    }
}

fn core_integrator(i: Integrator) -> orient_core::Integrator {
    match i {
        Integrator::Euler => orient_core::Integrator::Euler,
        Integrator::Exp => orient_core::Integrator::Exp,
        Integrator::Coning => orient_core::Integrator::Coning,
    }
}

/// The a-priori bound on `integrator`'s error on `motion` over intervals `s`, rad
/// (`None` for a replay: no closed form). See the README for the derivation; in
/// short, with `h` the largest interval and sums over the integrated intervals:
/// - rounding floor, every case: `1e-9 + 1e-13·steps`;
/// - constant rate: `exp`, `coning` exact; `euler` loses `(|ω|dt)³/12` per step
///   about the same axis: `1.5·|ω|³Σdt³/12`;
/// - ramp (fixed axis): `coning` exact on each linear piece (quadratic rate fit),
///   `2·|α|h²` per interval with a slope change; `exp` holds the newest rate,
///   losing `½α_k dt²` per step about the one axis, so the errors add as signed
///   scalars: `1.5·½|α|·|Σ±dt²|` (sign of the slope) plus the kink term;
///   `euler` adds `1.5·|ω|³Σdt³/12`;
/// - coning: `exp` drifts about the cone axis by `Ω³sin²β·dt³/24` per step
///   (the classical coning error of a one-sample algorithm), plus a bounded
///   `|ω|h/2` from holding the newest rate (the motion shifted by dt/2):
///   `2·Ω³sin²βΣdt³/24 + 1.5·|ω|h`;
///   `euler` adds `2·|ω|³Σdt³/12`; `coning` has a one-off O(h³) start-up error
///   (the first step fits a line) and an O(h⁴) drift:
///   `2·Ω³ sinβ h³/10 + 0.2·Ω⁵sin²βΣdt⁵`, which at 100 Hz is about 20× below the
///   `exp` figure, so a daemon integrating with `exp` fails the `coning` check.
pub fn tolerance(integrator: Integrator, motion: &Motion, s: &StepStats) -> Option<f64> {
    let floor = 1e-9 + 1e-13 * s.steps as f64;
    let h = s.max_dt;
    let w = motion.max_rate()?;
    let tangent = w.powi(3) * s.sum_dt3 / 12.0;
    let extra = match (motion, integrator) {
        (Motion::Replay(_), _) => return None,
        (&Motion::Constant { .. }, Integrator::Exp | Integrator::Coning) => 0.0,
        (&Motion::Constant { .. }, Integrator::Euler) => 1.5 * tangent,
        (&Motion::Ramp { alpha, .. }, Integrator::Coning) => {
            2.0 * s.kinks as f64 * alpha.abs() * h * h
        }
        (&Motion::Ramp { alpha, .. }, Integrator::Exp) => {
            1.5 * 0.5 * alpha.abs() * s.signed_dt2.abs()
                + 2.0 * s.kinks as f64 * alpha.abs() * h * h
        }
        (&Motion::Ramp { alpha, .. }, Integrator::Euler) => {
            1.5 * (0.5 * alpha.abs() * s.signed_dt2.abs() + tangent)
                + 2.0 * s.kinks as f64 * alpha.abs() * h * h
        }
        (&Motion::Coning { omega, beta }, i) => {
            let o = omega.abs();
            let sb = beta.sin().abs();
            let drift = o.powi(3) * sb * sb * s.sum_dt3 / 24.0;
            // Holding the newest rate over a step integrates the motion shifted
            // by about dt/2: a first-order error that does not accumulate (the
            // rate rotates with the cone) but reaches |ω|·h/2 between whole cone
            // periods.
            let hold = 1.5 * w * h;
            match i {
                Integrator::Exp => 2.0 * drift + hold,
                Integrator::Euler => 2.0 * (drift + tangent) + hold,
                Integrator::Coning => {
                    2.0 * o.powi(3) * sb * h.powi(3) / 10.0 + 0.2 * o.powi(5) * sb * sb * s.sum_dt5
                }
            }
        }
    };
    Some(floor + extra)
}

/// What the daemon showed of a stream at the end.
#[derive(Debug, Clone)]
pub struct Observed {
    /// `GET attitude`: `samples`.
    pub samples: u64,
    /// `GET attitude`: `t_ns`.
    pub t_ns: Option<u64>,
    /// `GET attitude`: `quaternion`.
    pub quaternion: Quat,
    /// `GET stream`: `counters.accepted` and the rejected total, if read.
    pub counters: Option<(u64, u64)>,
}

/// The verdict on one stream.
#[derive(Debug, Clone, Serialize)]
pub struct StreamCheck {
    /// Stream id.
    pub stream: String,
    /// Samples the harness saw acknowledged.
    pub accepted: u64,
    /// The daemon's `samples`.
    pub daemon_samples: u64,
    /// Rejected samples (harness's count).
    pub rejected: u64,
    /// Angle between the daemon's attitude and the reference integration, rad.
    pub reference_error_rad: f64,
    /// Angle between the daemon's attitude and the closed-form truth, rad.
    pub truth_error_rad: Option<f64>,
    /// The closed-form tolerance applied, rad.
    pub tolerance_rad: Option<f64>,
    /// Interval statistics the tolerance came from.
    pub steps: StepStats,
    /// Empty when the stream passed.
    pub failures: Vec<String>,
}

/// Compares `observed` with the ledger; `tolerance_override` replaces the derived
/// closed-form tolerance; `wrong_truth` rotates every expectation.
pub fn check(
    l: &Ledger,
    observed: &Observed,
    assumed: Integrator,
    motion: &Motion,
    tolerance_override: Option<f64>,
    wrong_truth: bool,
) -> StreamCheck {
    let mut failures = l.failures.clone();
    let skew = if wrong_truth {
        crate::motion::from_rotation_vector([0.0, 0.0, WRONG_TRUTH_RAD])
    } else {
        [0.0, 0.0, 0.0, 1.0]
    };
    let expect = |q: Quat| crate::motion::qmul(q, skew);
    check_counts(l, observed, &mut failures);
    let reference = expect(orient_core::quat::to_xyzw(&l.reference.attitude()));
    let reference_error_rad = crate::motion::angle_between(observed.quaternion, reference);
    if reference_error_rad.is_nan() || reference_error_rad > REFERENCE_TOLERANCE_RAD {
        failures.push(format!(
            "attitude differs from the harness's {assumed:?} integration of the acknowledged \
             samples by {reference_error_rad:.3e} rad (> {REFERENCE_TOLERANCE_RAD:e})"
        ));
    }
    let tol = tolerance_override.or_else(|| tolerance(assumed, motion, &l.steps));
    let truth = if l.steps.gaps > 0 {
        // The daemon held the attitude across a gap; the closed form does not apply.
        None
    } else {
        l.motion.truth(l.last_t_ns.unwrap_or(crate::motion::T0_NS))
    };
    let truth_error_rad =
        truth.map(|q| crate::motion::angle_between(observed.quaternion, expect(q)));
    if let (Some(e), Some(tol)) = (truth_error_rad, tol)
        && (e.is_nan() || e > tol)
    {
        failures.push(format!(
            "attitude is {e:.3e} rad from the closed-form truth (tolerance {tol:.3e} for {assumed:?})"
        ));
    }
    StreamCheck {
        stream: l.id.clone(),
        accepted: l.accepted,
        daemon_samples: observed.samples,
        rejected: l.rejected,
        reference_error_rad,
        truth_error_rad,
        tolerance_rad: tol.filter(|_| truth_error_rad.is_some()),
        steps: l.steps,
        failures,
    }
}

/// The daemon's sample count, newest time and counters against the ledger.
fn check_counts(l: &Ledger, observed: &Observed, failures: &mut Vec<String>) {
    if observed.samples < l.accepted {
        failures.push(format!(
            "missing samples: the daemon has {} but acknowledged {}",
            observed.samples, l.accepted
        ));
    } else if observed.samples > l.accepted {
        failures.push(format!(
            "extra samples (applied twice, or another writer): the daemon has {} but acknowledged {}",
            observed.samples, l.accepted
        ));
    }
    if observed.t_ns != l.last_t_ns {
        failures.push(format!(
            "newest t_ns is {:?}, the last acknowledged sample is {:?}",
            observed.t_ns, l.last_t_ns
        ));
    }
    if let Some((acc, rej)) = observed.counters
        && l.created
    {
        if acc != l.accepted {
            failures.push(format!(
                "counters.accepted {acc} != acknowledged {}",
                l.accepted
            ));
        }
        if rej != l.rejected {
            failures.push(format!(
                "counters.rejected {rej} != rejected {}",
                l.rejected
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use orient_wire::json::{Body, Counters, GyroFrame as WireFrame, StreamConfig};

    fn desc(q0: Quat) -> StreamDescription {
        StreamDescription {
            id: "s".into(),
            config: StreamConfig {
                initial_attitude: Some(q0),
                gyro_frame: WireFrame::Body,
                integrator: Integrator::Coning,
                max_rate: 100.0,
                max_gap_s: 1.0,
                history_s: 10.0,
                body: Body {
                    mass: 1.0,
                    point: [0.0; 3],
                    point_velocity: [0.0; 3],
                },
                estimator: Default::default(),
                gyro_bias: [0.0; 3],
                estimate_bias: false,
                rate_sample: Default::default(),
            },
            shm_key: 1,
            counters: Counters::default(),
        }
    }

    /// The tolerance is met by the harness's own reference integrator, for every
    /// motion and integrator (so a correct daemon passes), and the coning bound
    /// rejects `exp` on the coning motion (so it can catch a wrong integrator).
    #[test]
    fn tolerances_hold_for_the_reference_and_separate_integrators() {
        let motions = [
            Motion::Constant { omega: 2.0 },
            Motion::Ramp {
                omega0: 1.0,
                alpha: 0.8,
            },
            Motion::Coning {
                omega: std::f64::consts::TAU,
                beta: 10f64.to_radians(),
            },
        ];
        for m in &motions {
            for (jitter, n, seed) in [
                (0.0, 1000, 3),
                (0.2, 1000, 3),
                (0.2, 150, 9),
                (0.5, 3000, 5),
                (0.1, 6000, 1),
            ] {
                let sm = StreamMotion::new(m, 2, 4, 100.0, jitter, seed);
                let mut errs = Vec::new();
                for integ in [Integrator::Euler, Integrator::Exp, Integrator::Coning] {
                    let mut l = Ledger::new(&desc(sm.initial_attitude()), true, sm.clone(), integ);
                    let batch: Vec<Sample> = (0..n).map(|k| sm.sample(k)).collect();
                    l.accept(&batch);
                    let q = orient_core::quat::to_xyzw(&l.reference.attitude());
                    let e =
                        crate::motion::angle_between(q, sm.truth(l.last_t_ns.unwrap()).unwrap());
                    let tol = tolerance(integ, m, &l.steps).unwrap();
                    assert!(
                        e <= tol,
                        "{} {integ:?} j={jitter}: {e:e} > {tol:e}",
                        m.name()
                    );
                    errs.push((integ, e, tol));
                }
                if let Motion::Coning { .. } = m {
                    let (_, exp_err, _) = errs[1];
                    let (_, _, coning_tol) = errs[2];
                    assert!(exp_err > 3.0 * coning_tol, "{errs:?}");
                }
            }
        }
    }

    #[test]
    fn missing_extra_and_wrong_attitudes_fail() {
        let m = Motion::Constant { omega: 1.0 };
        let sm = StreamMotion::new(&m, 0, 1, 100.0, 0.0, 1);
        let mut l = Ledger::new(
            &desc(sm.initial_attitude()),
            true,
            sm.clone(),
            Integrator::Coning,
        );
        let batch: Vec<Sample> = (0..10).map(|k| sm.sample(k)).collect();
        l.accept(&batch);
        let good = Observed {
            samples: 10,
            t_ns: l.last_t_ns,
            quaternion: orient_core::quat::to_xyzw(&l.reference.attitude()),
            counters: Some((10, 0)),
        };
        let ok = check(&l, &good, Integrator::Coning, &m, None, false);
        assert!(ok.failures.is_empty(), "{:?}", ok.failures);
        for (obs, what) in [
            (
                Observed {
                    samples: 9,
                    ..good.clone()
                },
                "missing",
            ),
            (
                Observed {
                    samples: 11,
                    ..good.clone()
                },
                "extra",
            ),
            (
                Observed {
                    quaternion: [0.0, 0.0, 0.0, 1.0],
                    ..good.clone()
                },
                "integration",
            ),
        ] {
            let c = check(&l, &obs, Integrator::Coning, &m, None, false);
            assert!(
                c.failures.iter().any(|f| f.contains(what)),
                "{what}: {:?}",
                c.failures
            );
        }
        let wrong = check(&l, &good, Integrator::Coning, &m, None, true);
        assert!(wrong.failures.len() >= 2, "{:?}", wrong.failures);
    }
}
