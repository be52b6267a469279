//! Orientation estimation (contract v1.1, "Estimation"): the gyro propagation
//! of [`crate::integrate`] plus gyro-bias estimation and, for `imu` and `marg`
//! streams, accelerometer (inclination) and magnetometer (heading) correction.
//!
//! The `gyro` estimator with no bias estimation is [`Propagator`] exactly (bit
//! for bit: the configured bias is subtracted from each rate, which is exact
//! for a zero bias). Everything else is a complementary structure after VQF
//! (Laidig & Seel 2023), written here from the paper's description:
//! - the gyro (bias-corrected) is integrated into `q_i`, body → an
//!   almost-inertial frame ([`Propagator`], any integrator, `rate_sample`);
//! - [`inclination`]: the accelerometer, rotated into that frame and
//!   low-passed there, turns a tilt correction `q_a` so that gravity points up;
//! - [`heading`]: the magnetometer, in the tilt-corrected frame, turns a heading
//!   correction `δ` about the world z axis towards north, unless disturbed;
//! - the attitude is `Rz(δ) ⊗ q_a ⊗ q_i` (`imu`: `δ = 0`);
//! - [`bias`]: a Kalman filter on the gyro bias, fed at [`rest`] by the
//!   low-passed gyro and in motion by the inclination correction's rate;
//! - [`covariance`]: the attitude error covariance those corrections leave.
//!
//! Parameters ([`params`]) are fixed: one set for every stream. The step
//! allocates nothing.

mod bias;
mod covariance;
mod hardiron;
mod heading;
mod inclination;
mod lowpass;
mod params;
mod persist;
mod rest;

pub use crate::integrate::RateSample;
use crate::integrate::{
    GyroFrame, Propagator, PropagatorConfig, PropagatorState, StepError, StepOutcome,
};
use crate::quat::{Quat, Vec3, conj, identity, mul, quat};
use crate::rotation::{rotate, unit_to_matrix};
use bias::BiasFilter;
use covariance::{CovStep, Covariance};
use hardiron::HardIron;
use heading::{Heading, HeadingUpdate};
use inclination::Inclination;
use lowpass::LowPassN;
use nalgebra::{Matrix2x3, Matrix3, Vector2};
use params::{Gains, HEADING_INIT, INCL_INIT};
use persist::{LAYOUT_TAG, Reader, push_flag};
use rest::Rest;

/// Which sensors a stream fuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum EstimatorKind {
    /// Gyro only: the v1 propagation (optionally with bias estimation at rest).
    #[default]
    Gyro,
    /// Gyro + accelerometer: inclination corrected, heading integrated. World ENU.
    Imu,
    /// Gyro + accelerometer + magnetometer: the whole attitude, ENU, y to magnetic north.
    Marg,
}

/// Static settings of an [`Estimator`] (validated by the engine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Which sensors are fused.
    pub kind: EstimatorKind,
    /// Integrator, gyro frame and gap of the propagation.
    pub propagator: PropagatorConfig,
    /// What a gyro sample is.
    pub rate_sample: RateSample,
    /// rad/s, subtracted from every rate (the start value when estimated).
    pub gyro_bias: Vec3,
    /// Whether the bias is estimated.
    pub estimate_bias: bool,
    /// The start attitude; `None`: `imu`/`marg` take it from the first
    /// accelerometer (and magnetometer) sample, `gyro` starts at the identity.
    pub initial_attitude: Option<Quat>,
}

/// One sample as the estimator takes it: time, gyro rate (rad/s, in the
/// configured gyro frame) and, optionally, specific force (m/s²) and magnetic
/// field (any unit, the same for the whole stream). All values finite
/// (validated by the engine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// ns, strictly increasing.
    pub t_ns: u64,
    /// rad/s.
    pub gyro: Vec3,
    /// m/s², body frame.
    pub acc: Option<Vec3>,
    /// Any unit, body frame.
    pub mag: Option<Vec3>,
}

/// What a reader gets besides the attitude (contract: the attitude document's
/// v1.1 fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateView {
    /// rad/s: the current bias estimate, or the configured value.
    pub gyro_bias: Vec3,
    /// rad/s: the largest standard deviation of the bias over the three axes;
    /// `None` when the bias is not estimated.
    pub gyro_bias_sigma: Option<f64>,
    /// Rest detected at the newest sample.
    pub rest: bool,
    /// `marg`: a magnetic disturbance detected now; otherwise false.
    pub mag_disturbed: bool,
    /// rad², row-major, world frame (rotation vector of `q_true ⊗ q⁻¹`);
    /// `None` where no uncertainty is kept. Symmetric positive semi-definite.
    pub orientation_covariance: Option<[f64; 9]>,
}

/// The complete dynamic state of an [`Estimator`], as plain data, so an
/// adapter can persist it and restore an estimator that continues bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorState {
    /// The gyro propagation's state (attitude and the last rate samples).
    pub propagator: PropagatorState,
    /// Everything else (bias, filters, covariance, rest detector), as numbers
    /// whose layout is this module's ([`Estimator::restore`] reads it back;
    /// an empty or foreign vector restores the start values). Integers and
    /// flags are stored exactly (integers < 2⁵³).
    pub filter: Vec<f64>,
}

/// Estimates one stream's attitude from its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimator {
    config: EstimatorConfig,
    /// Integrates the bias-corrected gyro: the attitude itself for `gyro`, the
    /// body → inertial-frame rotation `q_i` for `imu`/`marg`.
    prop: Propagator,
    f: Filter,
}

/// Everything besides the propagation (unused by a `gyro` stream that does
/// not estimate its bias).
#[derive(Debug, Clone, PartialEq)]
struct Filter {
    gains: Gains,
    bias: BiasFilter,
    rest: Rest,
    /// `None` until the first usable accelerometer sample (`imu`/`marg`).
    incl: Option<Inclination>,
    heading: Heading,
    /// `marg`: the body-fixed magnetometer offset.
    hard_iron: HardIron,
    cov: Covariance,
    /// The bias's motion measurement's low-passes.
    motion_lp: bias::MotionLp,
}

impl Filter {
    fn new(config: &EstimatorConfig) -> Self {
        let exact = config.initial_attitude.is_some();
        // With an initial attitude the tilt correction starts at the identity
        // (q_i is that attitude); the low-pass starts at the first sample.
        let (incl_var, heading_var) = if exact {
            (0.0, 0.0)
        } else {
            (INCL_INIT * INCL_INIT, 0.0)
        };
        Self {
            gains: Gains::new(0.0),
            bias: BiasFilter::new(config.gyro_bias),
            rest: Rest::new(),
            incl: None,
            heading: Heading::new(0.0, exact || config.kind != EstimatorKind::Marg),
            hard_iron: HardIron::new(),
            cov: Covariance::new(incl_var, heading_var),
            motion_lp: None,
        }
    }

    /// `Rz(δ) ⊗ q_a ⊗ q_i` (`q_a ⊗ q_i` without a heading; `q_i` before the
    /// first accelerometer sample).
    fn compose(&self, kind: EstimatorKind, q_i: &Quat) -> Quat {
        let Some(inc) = self.incl.as_ref() else {
            return *q_i;
        };
        let q6 = mul(&inc.q_a, q_i);
        if kind != EstimatorKind::Marg || !self.heading.started {
            return q6;
        }
        let (s, c) = (0.5 * self.heading.delta).sin_cos();
        let q = mul(&quat(0.0, 0.0, s, c), &q6);
        crate::quat::normalize(&q).unwrap_or(q6)
    }

    /// One usable magnetometer sample (`marg`): the hard-iron fit, then the
    /// heading (once the tilt-corrected attitude exists: `r6`, its matrix).
    /// `w` is the body rate (rad/s), `rate` its norm. Returns the heading
    /// correction's gain if the heading was corrected.
    fn mag_step(
        &mut self,
        m: &Vec3,
        r6: Option<&Matrix3<f64>>,
        (w, rate): (&Vec3, f64),
        dt: f64,
    ) -> Option<f64> {
        let g = self.gains;
        self.hard_iron.step(m, rate, dt);
        let r6 = r6?;
        let mc = self.hard_iron.correct(m);
        let m6 = r6 * mc;
        let turn = r6 * mc.cross(w);
        let var = (self.cov.heading_var(), self.cov.incl_var());
        match self.heading.step(&m6, &turn, rate, var, dt, &g) {
            HeadingUpdate::Started => {
                self.cov.restart_heading(HEADING_INIT * HEADING_INIT);
                None
            }
            HeadingUpdate::Corrected(k) => Some(k),
            HeadingUpdate::Rejected => None,
        }
    }

    fn save(&self, w: &mut Vec<f64>) {
        w.push(self.gains.dt);
        self.bias.save(w);
        self.rest.save(w);
        push_flag(w, self.incl.is_some());
        self.incl
            .unwrap_or_else(|| Inclination::new(Vec3::zeros(), identity()))
            .save(w);
        self.heading.save(w);
        self.cov.save(w);
        self.hard_iron.save(w);
        w.push(f64::from(self.heading.averaged));
        w.push(f64::from(self.heading.proven_s));
        self.heading.delay.save(w);
        LowPassN::save(&self.motion_lp, w);
        w.push(self.cov.gravity);
        self.cov.save_scale(w);
    }

    fn load(r: &mut Reader<'_>) -> Option<Self> {
        let gains = Gains::new(r.f64()?);
        let bias = BiasFilter::load(r)?;
        let rest = Rest::load(r)?;
        let has_incl = r.flag()?;
        let incl = Inclination::load(r)?;
        let mut heading = Heading::load(r)?;
        let mut cov = Covariance::load(r)?;
        // A state saved before the hard-iron fit existed ends here.
        let hard_iron = if r.is_empty() {
            HardIron::new()
        } else {
            HardIron::load(r)?
        };
        // And one saved before the heading's start averaging, here (it
        // continues at the regular gain).
        if !r.is_empty() {
            let n = r.f64()?;
            // A count (exact in an f64); anything else is foreign.
            if !(0.0..=f64::from(u32::MAX)).contains(&n) || n.fract() != 0.0 {
                return None;
            }
            heading.averaged = n as u32;
            // Written from an f32, so exactly one.
            heading.proven_s = r.f64()? as f32;
            heading.delay = heading::MagDelay::load(r)?;
        }
        // And one saved before the motion measurement was low-passed, here
        // (its low-passes start at the next accelerometer sample).
        let motion_lp = if r.is_empty() {
            None
        } else {
            LowPassN::load(r)?
        };
        // And one saved before the accelerometer's gravity was learnt, here
        // (learnt again from the next sample).
        if !r.is_empty() {
            // A norm, or 0: not yet seen (the reader refuses what is not
            // finite); a negative one is foreign.
            let g = r.f64()?;
            if g < 0.0 {
                return None;
            }
            cov.gravity = g;
        }
        // And one saved before the scale factor's sensitivities, here (they
        // start at 0: the covariance forgets what the scale factor did).
        if !r.is_empty() {
            cov.load_scale(r)?;
        }
        Some(Self {
            gains,
            bias,
            rest,
            incl: has_incl.then_some(incl),
            heading,
            hard_iron,
            cov,
            motion_lp,
        })
    }
}

fn is_usable(v: &Vec3) -> bool {
    let n = v.norm_squared();
    n > 1e-18 && n.is_finite()
}

impl Estimator {
    /// A fresh estimator.
    #[must_use]
    pub fn new(config: EstimatorConfig) -> Self {
        let q0 = config.initial_attitude.unwrap_or_else(identity);
        Self {
            prop: Propagator::new(q0, Self::prop_config(&config)),
            f: Filter::new(&config),
            config,
        }
    }

    /// The propagation's settings: the stream's, except that `imu`/`marg`
    /// integrate body rates (a world-frame rate is rotated into the body
    /// with the current estimate first).
    fn prop_config(config: &EstimatorConfig) -> PropagatorConfig {
        let mut p = config.propagator;
        if config.kind != EstimatorKind::Gyro {
            p.frame = GyroFrame::Body;
        }
        p
    }

    /// Whether this stream is the v1 propagation exactly.
    fn is_plain(&self) -> bool {
        self.config.kind == EstimatorKind::Gyro && !self.config.estimate_bias
    }

    /// Rebuilds an estimator from saved state (see [`EstimatorState`]).
    #[must_use]
    pub fn restore(config: EstimatorConfig, state: &EstimatorState) -> Self {
        let mut r = Reader::new(&state.filter);
        let f = (r.f64() == Some(LAYOUT_TAG))
            .then(|| Filter::load(&mut r))
            .flatten()
            .filter(|_| r.is_empty())
            .unwrap_or_else(|| Filter::new(&config));
        Self {
            prop: Propagator::restore(Self::prop_config(&config), state.propagator),
            f,
            config,
        }
    }

    /// The dynamic state, as plain data.
    #[must_use]
    pub fn state(&self) -> EstimatorState {
        let filter = if self.is_plain() {
            Vec::new()
        } else {
            let mut w = vec![LAYOUT_TAG];
            self.f.save(&mut w);
            w
        };
        EstimatorState {
            propagator: *self.prop.state(),
            filter,
        }
    }

    /// The static settings.
    #[must_use]
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Checks that a sample at `t_ns` would be accepted, without changing anything.
    pub fn check(&self, t_ns: u64) -> Result<(), StepError> {
        self.prop.check(t_ns)
    }

    /// Applies one sample. On error nothing changes.
    pub fn step(&mut self, s: &ImuSample) -> Result<StepOutcome, StepError> {
        if self.is_plain() {
            return self.prop.step_sampled(
                s.t_ns,
                s.gyro - self.config.gyro_bias,
                self.config.rate_sample,
            );
        }
        self.prop.check(s.t_ns)?;
        let prev_t_ns = self.prop.last_t_ns();
        let fused = self.config.kind != EstimatorKind::Gyro;
        let mut rate = s.gyro - self.current_bias();
        if fused && self.config.propagator.frame == GyroFrame::World {
            rate = rotate(&conj(&self.attitude()), &rate);
        }
        let outcome = self
            .prop
            .step_sampled(s.t_ns, rate, self.config.rate_sample)?;
        let dt = match (outcome, prev_t_ns) {
            (StepOutcome::Integrated, Some(p)) => (s.t_ns - p) as f64 * 1e-9,
            _ => 0.0,
        };
        let gap = outcome == StepOutcome::Gap;
        self.filter_step(s, dt, gap);
        Ok(outcome)
    }

    fn current_bias(&self) -> Vec3 {
        if self.config.estimate_bias {
            self.f.bias.b
        } else {
            self.config.gyro_bias
        }
    }

    /// Everything after the propagation, for one sample (`dt` 0 for the first
    /// sample and after a gap).
    fn filter_step(&mut self, s: &ImuSample, dt: f64, gap: bool) {
        let fused = self.config.kind != EstimatorKind::Gyro;
        let f = &mut self.f;
        if dt > 0.0 && !f.gains.covers(dt) {
            f.gains = Gains::new(dt);
        }
        let g = f.gains;
        let acc = s.acc.filter(|a| fused && is_usable(a));
        if gap {
            f.rest.restart();
        }
        let bias_ref = if self.config.estimate_bias {
            f.bias.b
        } else {
            self.config.gyro_bias
        };
        f.rest.step(s.gyro, acc, bias_ref, dt, &g);
        let rest = f.rest.is_rest();
        if self.config.estimate_bias {
            f.bias.predict(dt);
        }
        let q_i = self.prop.attitude();
        let mut k_incl = None;
        let mut correction = None;
        if let Some(a) = acc {
            let a_i = rotate(&q_i, &a);
            match f.incl.as_mut() {
                None => {
                    let q_a = if self.config.initial_attitude.is_some() {
                        identity()
                    } else {
                        Inclination::level(&a_i)
                    };
                    f.incl = Some(Inclination::new(a_i, q_a));
                }
                Some(inc) if gap || dt == 0.0 => {
                    inc.restart(a_i);
                    f.motion_lp = None;
                }
                Some(inc) => {
                    let c = inc.step(a_i, &g);
                    f.cov
                        .observe_acc(inc.low_passed().norm(), g.k_acc, g.k_acc_norm);
                    k_incl = Some(g.k_acc);
                    correction = Some(c);
                }
            }
        }
        // The tilt-corrected attitude's matrix, once per sample: the bias's
        // motion update, the magnetometer and the covariance use it.
        let r6 = f
            .incl
            .as_ref()
            .map(|inc| unit_to_matrix(&mul(&inc.q_a, &q_i)));
        if let (Some(c), Some(r), true) = (correction, r6.as_ref(), self.config.estimate_bias) {
            let h: Matrix2x3<f64> = match self.config.propagator.frame {
                GyroFrame::Body => r.fixed_rows::<2>(0).into_owned(),
                GyroFrame::World => Matrix3::<f64>::identity().fixed_rows::<2>(0).into_owned(),
            };
            let rate = Vector2::new(-c.x / dt, -c.y / dt);
            f.bias
                .motion_step(&mut f.motion_lp, &h, rate, rest, &g.acc_lp);
        }
        if let (true, Some(z)) = (self.config.estimate_bias && rest, f.rest.gyro_lp()) {
            f.bias.rest_update(z);
        }
        let mag = s
            .mag
            .filter(|m| self.config.kind == EstimatorKind::Marg && is_usable(m));
        let w = self.prop.body_rate();
        let rate = w.norm();
        let k_heading = mag.and_then(|m| f.mag_step(&m, r6.as_ref(), (&w, rate), dt));
        if let (true, Some(r)) = (fused, r6.as_ref()) {
            // The diagonal of R P Rᵀ: the heading rotation about z leaves its
            // zz entry and xx + yy unchanged, so the tilt-corrected R serves.
            let bias_world = if self.config.estimate_bias {
                let p = &f.bias.p;
                Vec3::from_fn(|i, _| {
                    let row = r.row(i);
                    (row * p * row.transpose())[(0, 0)]
                })
            } else {
                Vec3::zeros()
            };
            f.cov.step(&CovStep {
                dt,
                bias_world,
                rate,
                k_incl,
                k_heading,
                w: &w,
                r,
            });
        }
    }

    /// `Rz(δ) ⊗ q_a ⊗ q_i` for the given `q_i`.
    fn attitude_of(&self, q_i: &Quat) -> Quat {
        self.f.compose(self.config.kind, q_i)
    }

    /// The attitude estimate (body → world), unit norm.
    #[must_use]
    pub fn attitude(&self) -> Quat {
        if self.config.kind == EstimatorKind::Gyro {
            return self.prop.attitude();
        }
        self.attitude_of(&self.prop.attitude())
    }

    /// The newest sample's time.
    #[must_use]
    pub fn last_t_ns(&self) -> Option<u64> {
        self.prop.last_t_ns()
    }

    /// The bias-corrected body rate at the newest sample, body frame, rad/s.
    #[must_use]
    pub fn body_rate(&self) -> Vec3 {
        self.prop.body_rate()
    }

    /// Its derivative, rad/s².
    #[must_use]
    pub fn body_angular_acceleration(&self) -> Vec3 {
        self.prop.body_angular_acceleration()
    }

    /// Bias, rest, disturbance and covariance.
    #[must_use]
    pub fn view(&self) -> EstimateView {
        let fused = self.config.kind != EstimatorKind::Gyro;
        EstimateView {
            gyro_bias: self.current_bias(),
            gyro_bias_sigma: self.config.estimate_bias.then(|| self.f.bias.sigma()),
            rest: !self.is_plain() && self.f.rest.is_rest(),
            mag_disturbed: self.config.kind == EstimatorKind::Marg
                && (self.f.heading.disturbed || self.f.hard_iron.active),
            orientation_covariance: fused.then(|| self.f.cov.matrix()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::Integrator;
    use crate::rotation::from_rotation_vector;

    /// Yaw and roll swinging back and forth (about 1.3 and 0.45 rad/s).
    fn swing(t: f64) -> Quat {
        let yaw = from_rotation_vector(&Vec3::new(0.0, 0.0, (1.3 * t).sin()));
        let roll = from_rotation_vector(&Vec3::new(0.5 * (0.9 * t).sin(), 0.0, 0.0));
        mul(&yaw, &roll)
    }

    /// A `marg` estimator's settings for the synthetic tests (instant
    /// rates: `swing` is sampled at instants).
    fn marg_config(estimate_bias: bool) -> EstimatorConfig {
        EstimatorConfig {
            kind: EstimatorKind::Marg,
            propagator: PropagatorConfig {
                integrator: Integrator::Coning,
                frame: GyroFrame::Body,
                max_gap_ns: 1_000_000_000,
            },
            rate_sample: RateSample::Instant,
            gyro_bias: Vec3::zeros(),
            estimate_bias,
            initial_attitude: None,
        }
    }

    /// Sample `k` (200 Hz) of a body at attitude `q` turning at body rate
    /// `w`, under gravity and a field of dip 72° (as in BROAD's lab), whose
    /// magnetometer reads it at attitude `q_mag`.
    fn imu_sample(k: u64, q: &Quat, w: Vec3, q_mag: &Quat) -> ImuSample {
        ImuSample {
            t_ns: k * 5_000_000,
            gyro: w,
            acc: Some(rotate(&conj(q), &Vec3::new(0.0, 0.0, 9.81))),
            mag: Some(rotate(&conj(q_mag), &Vec3::new(0.0, 15.0, -45.0))),
        }
    }

    /// Sample `k` (200 Hz) of the body held still at `swing(0)` before
    /// sample `start`, then swinging from there (`swing(t − t_start)`).
    fn swing_sample(k: u64, start: u64) -> ImuSample {
        let t = k.saturating_sub(start) as f64 / 200.0;
        let (q, w) = if k < start {
            (swing(0.0), Vec3::zeros())
        } else {
            (swing(t), orient_testkit::numeric_body_rate(swing, t))
        };
        imu_sample(k, &q, w, &q)
    }

    /// How much of a 0.1 rad heading error, put in now, is left after 2 s
    /// more of the body held still.
    fn heading_error_left(e: &mut Estimator, k: &mut u64) -> f64 {
        let before = e.f.heading.delta;
        e.f.heading.delta += 0.1;
        for _ in 0..400 {
            *k += 1;
            e.step(&swing_sample(*k, u64::MAX)).unwrap();
        }
        (e.f.heading.delta - before) / 0.1
    }

    #[test]
    fn the_start_field_is_followed_at_half_gain_until_it_held_through_motion() {
        // 12 s at rest: the start averaging is over, the field not proven.
        let at_rest = || {
            let mut e = Estimator::new(marg_config(false));
            for k in 0..2400 {
                e.step(&swing_sample(k, u64::MAX)).unwrap();
            }
            e
        };
        let (mut e, mut k) = (at_rest(), 2399);
        let unproven = heading_error_left(&mut e, &mut k);
        // The same, with the field taken as proven.
        let (mut e, mut k) = (at_rest(), 2399);
        e.f.heading.proven_s = params::MAG_PROVEN_S as f32;
        let proven = heading_error_left(&mut e, &mut k);
        // Gain k per sample: (1 − k)^400 left; τ = 9 s at 200 Hz.
        let k_mag = -(-0.005f64 / 9.0).exp_m1();
        let full = (1.0 - k_mag).powi(400);
        let half = (1.0 - k_mag / 2.0).powi(400);
        assert!(
            (unproven - half).abs() < 0.01,
            "unproven: {unproven} left, half gain {half}"
        );
        assert!(
            (proven - full).abs() < 0.01,
            "proven: {proven} left, full gain {full}"
        );
        // Motion proves it: 5 s are not enough, 20 s are (the swing turns
        // faster than the 20 °/s that count about two thirds of the time).
        let mut e = at_rest();
        let mut k = 2399;
        for (seconds, proven) in [(5, false), (15, true)] {
            for _ in 0..200 * seconds {
                k += 1;
                e.step(&swing_sample(k, 2400)).unwrap();
            }
            assert_eq!(
                e.f.heading.proven_s >= params::MAG_PROVEN_S as f32,
                proven,
                "after {seconds} s more of motion: {} s",
                e.f.heading.proven_s
            );
        }
    }

    /// The delay a `marg` estimator finds after 90 s of `swing` whose
    /// magnetometer reads the field of `delay_s` earlier.
    fn estimated_delay(delay_s: f64) -> f64 {
        let mut e = Estimator::new(marg_config(true));
        for k in 0..18_000u64 {
            let t = k as f64 / 200.0;
            let w = orient_testkit::numeric_body_rate(swing, t);
            e.step(&imu_sample(k, &swing(t), w, &swing(t - delay_s)))
                .unwrap();
        }
        e.f.heading.delay.tau()
    }

    #[test]
    fn the_magnetometer_delay_is_found_and_none_is_found_where_there_is_none() {
        let found = estimated_delay(0.015);
        assert!((found - 0.015).abs() < 0.002, "found {found} s for 15 ms");
        let found = estimated_delay(0.0);
        assert!(found.abs() < 0.002, "found {found} s for none");
        let found = estimated_delay(-0.01);
        assert!((found + 0.01).abs() < 0.002, "found {found} s for −10 ms");
    }
}
