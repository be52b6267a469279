//! Heading from the magnetometer (`marg`), with disturbance rejection (after
//! VQF and x-io Fusion). The field, seen in the tilt-corrected frame, should
//! point north (+y, ENU); the heading correction `δ` (a rotation about the
//! world z axis) follows it at [`TAU_MAG_S`](super::params::TAU_MAG_S).
//!
//! A disturbance is a field whose norm or dip leaves the reference (learnt
//! while undisturbed). During one the heading is not corrected (the gyro
//! carries it), for at most [`MAG_MAX_REJECTION_S`] (then at a reduced gain);
//! a new field that stays consistent while the body moves for [`MAG_NEW_S`]
//! becomes the reference (recovery: a magnet that stays, a new room).

use super::params::{
    Gains, MAG_DELAY_MAX_S, MAG_DELAY_MAX_TURN, MAG_DELAY_MEAN_S, MAG_DELAY_MEMORY_S,
    MAG_DELAY_MIN_GYRO, MAG_DELAY_PRIOR, MAG_DIP_TH, MAG_GATE_SIGMAS, MAG_HEADING_NOISE,
    MAG_MAX_REJECTION_S, MAG_MIN_UNDISTURBED_S, MAG_NEW_MIN_GYRO, MAG_NEW_S, MAG_NORM_TH,
    MAG_PROVEN_S, MAG_REJECTION_FACTOR, MAG_UNPROVEN_FACTOR,
};
use super::persist::{Reader, push_flag};
use crate::quat::Vec3;
use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Heading {
    /// Rotation about the world z axis applied after the tilt correction (rad).
    pub delta: f64,
    /// Whether `delta` was taken from a magnetometer sample yet.
    pub started: bool,
    /// Current (lightly low-passed) norm and dip of the field.
    cur: [f64; 2],
    /// The reference norm and dip.
    reference: [f64; 2],
    /// A candidate new reference, and how long it held while moving (s).
    candidate: [f64; 2],
    candidate_s: f64,
    /// A disturbance is detected now.
    pub disturbed: bool,
    /// How long the field has looked undisturbed (s).
    undisturbed_s: f64,
    /// Time spent rejecting (s), refilled while undisturbed.
    rejected_s: f64,
    /// Magnetometer samples the heading was taken from so far (the first
    /// included), counted while their mean is the better estimate: the
    /// gain is `max(1/n, k_mag)`, so the start is the running mean of the
    /// first samples instead of the first alone.
    pub averaged: u32,
    /// How long the field has held (undisturbed) while the body moved since
    /// the start (s), up to [`MAG_PROVEN_S`]: a field seen only from one
    /// orientation cannot be told from a local disturbance, so until then
    /// the heading follows it at a reduced gain.
    pub proven_s: f32,
    /// The magnetometer's delay behind the gyro, estimated (see
    /// [`MagDelay`]).
    pub delay: MagDelay,
    /// `tan²` of the reference dip, rounded to [`DIP_STEP`], and that
    /// rounded dip's index: a cache of a function of the reference alone
    /// (not saved: a restored estimator computes the same values).
    tan2_dip: (i16, f32),
}

/// The resolution of the dip whose `tan²` the heading gate uses (rad).
const DIP_STEP: f64 = 1.0 / 4096.0;

impl Heading {
    /// `tan²` of the reference dip (rounded to [`DIP_STEP`]), cached.
    fn tan2_dip(&mut self) -> f64 {
        // A dip is within ±π/2, so the index within ±6434: shifted to be
        // positive, truncation rounds it (a cast, not a libm call).
        let index = ((self.reference[1] / DIP_STEP + 8192.5) as i32 - 8192) as i16;
        if index != self.tan2_dip.0 {
            let t = (f64::from(index) * DIP_STEP).tan();
            self.tan2_dip = (index, (t * t) as f32);
        }
        f64::from(self.tan2_dip.1)
    }
}

/// The magnetometer's time offset behind the gyro, estimated online.
///
/// A magnetometer's own filtering delays it: a field read at `t` is the
/// field of `t − τ`. The body turns meanwhile, so its heading is off by `τ`
/// times the rate at which the heading of the field changes — in BROAD's
/// lab (dip 72°) about 15 ms, which makes the raw heading in fast motion
/// 5–10° off (its spread, against the motion-capture truth) instead of 3°.
/// Rotating the field forward by `τ` (body rate `ω`: `m + τ (m × ω)`, to
/// first order, at `m`'s norm) removes that. `τ` is the least-squares fit of
/// the heading innovation on that rotation's effect on the heading
/// ([`MagDelay::update`]), over the last [`MAG_DELAY_MEMORY_S`] of accepted
/// samples in motion, shrunk towards 0 by a prior weight, and bounded to
/// ±[`MAG_DELAY_MAX_S`]: a sensor without a delay keeps `τ ≈ 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct MagDelay {
    /// −Σ innovation · slope · dt, forgotten (rad²), of the deviations from
    /// the means below.
    num: f64,
    /// Σ slope² · dt, forgotten ((rad/s)² s).
    den: f64,
    /// The low-passed innovation and slope (over [`MAG_DELAY_MEAN_S`]):
    /// the fit takes only their deviations from these, so a slowly varying
    /// heading error, or a turn that keeps one direction, does not pass for
    /// a delay. (f32: means of quantities that are fitted, not integrated.)
    mean_innovation: f32,
    mean_slope: f32,
}

impl MagDelay {
    /// One accepted sample: the innovation `innovation` (rad) that the
    /// field read as it came left, and `slope` (rad/s), how fast the
    /// field's heading turns (`d heading / d τ`).
    fn update(&mut self, innovation: f64, slope: f64, dt: f64) {
        // A delay τ leaves the raw heading behind by τ · slope: the
        // innovation is the heading error minus that, and the error (slow)
        // does not follow the slope (which changes sign as the body turns
        // back and forth). Each sample weighs its interval.
        let keep = 1.0 - (dt / MAG_DELAY_MEMORY_S).min(1.0);
        let k = (dt / MAG_DELAY_MEAN_S).min(1.0);
        let mi = f64::from(self.mean_innovation);
        let mi = mi + k * (innovation - mi);
        let ms = f64::from(self.mean_slope);
        let ms = ms + k * (slope - ms);
        self.mean_innovation = mi as f32;
        self.mean_slope = ms as f32;
        let (innovation, slope) = (innovation - mi, slope - ms);
        self.num = keep * self.num - innovation * slope * dt;
        self.den = keep * self.den + slope * slope * dt;
    }

    /// The current estimate (s).
    pub(crate) fn tau(&self) -> f64 {
        let tau = self.num / (self.den + MAG_DELAY_PRIOR);
        if tau.is_finite() {
            tau.clamp(-MAG_DELAY_MAX_S, MAG_DELAY_MAX_S)
        } else {
            0.0
        }
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        w.extend_from_slice(&[
            self.num,
            self.den,
            f64::from(self.mean_innovation),
            f64::from(self.mean_slope),
        ]);
    }

    pub(crate) fn load(r: &mut Reader<'_>) -> Option<Self> {
        Some(Self {
            num: r.f64()?,
            den: r.f64()?,
            // Written from f32s, so exactly one each.
            mean_innovation: r.f64()? as f32,
            mean_slope: r.f64()? as f32,
        })
    }
}

/// What one magnetometer sample did to the heading.
pub(crate) enum HeadingUpdate {
    /// The heading was taken from this sample (the first).
    Started,
    /// Corrected with gain `k` (fraction of the heading error removed).
    Corrected(f64),
    /// Not corrected (disturbed, or no horizontal field).
    Rejected,
}

fn wrap(a: f64) -> f64 {
    // Inputs are differences of angles in [−π, π] (so within ±2π) or sums of
    // one such angle and a fraction of another; `%` only for anything else.
    let mut a = if a.abs() <= 3.0 * PI {
        a
    } else {
        a % (2.0 * PI)
    };
    if a > PI {
        a -= 2.0 * PI;
    } else if a < -PI {
        a += 2.0 * PI;
    }
    a
}

/// Norm and dip of `m`, given its norm and horizontal part.
fn norm_dip(m: &Vec3, norm: f64, horizontal: f64) -> [f64; 2] {
    [norm, m.z.atan2(horizontal)]
}

fn consistent(a: &[f64; 2], reference: &[f64; 2]) -> bool {
    (a[0] - reference[0]).abs() <= MAG_NORM_TH * reference[0]
        && (a[1] - reference[1]).abs() <= MAG_DIP_TH
}

impl Heading {
    pub(crate) fn new(delta: f64, started: bool) -> Self {
        Self {
            delta,
            started,
            cur: [0.0; 2],
            reference: [0.0; 2],
            candidate: [0.0; 2],
            candidate_s: 0.0,
            disturbed: false,
            undisturbed_s: 0.0,
            rejected_s: 0.0,
            averaged: 0,
            proven_s: 0.0,
            delay: MagDelay::default(),
            tan2_dip: (i16::MIN, 0.0),
        }
    }

    /// One magnetometer sample `m` in the tilt-corrected frame (hard-iron
    /// corrected) and `turn`, `m × ω` in that frame (how the field moves in
    /// the body, per second, as the body turns at `ω`); `gyro_norm` the
    /// current rate (rad/s); the heading's and the inclination's variance
    /// (rad²); `dt` the interval (s).
    pub(crate) fn step(
        &mut self,
        m: &Vec3,
        turn: &Vec3,
        gyro_norm: f64,
        (heading_var, incl_var): (f64, f64),
        dt: f64,
        g: &Gains,
    ) -> HeadingUpdate {
        let horizontal = (m.x * m.x + m.y * m.y).sqrt();
        let norm = m.norm();
        if !horizontal.is_finite() || horizontal <= 1e-9 * norm.max(f64::MIN_POSITIVE) {
            return HeadingUpdate::Rejected;
        }
        // How fast the field's heading turns, and the field moved forward
        // by the magnetometer's delay (at its own norm).
        let slope = (m.y * turn.x - m.x * turn.y) / (horizontal * horizontal);
        let raw = m.x.atan2(m.y);
        // The forward move is first order in τ|ω|: it is capped at
        // MAG_DELAY_MAX_TURN (a saturated or spinning gyro).
        let tau = self.delay.tau();
        let shift = tau * gyro_norm;
        let tau = if shift.abs() > MAG_DELAY_MAX_TURN {
            tau * (MAG_DELAY_MAX_TURN / shift.abs())
        } else {
            tau
        };
        let ahead = m + turn * tau;
        let m = &(ahead * (norm / ahead.norm()));
        if !m.iter().all(|c| c.is_finite()) {
            return HeadingUpdate::Rejected;
        }
        let horizontal = (m.x * m.x + m.y * m.y).sqrt();
        if horizontal <= 1e-9 * norm {
            return HeadingUpdate::Rejected;
        }
        let measured = m.x.atan2(m.y);
        let nd = norm_dip(m, norm, horizontal);
        if !self.reference[0].is_normal() {
            // First sample: it is the reference and the heading.
            self.cur = nd;
            self.reference = nd;
            self.candidate = nd;
        } else {
            let k = g.k_mag_current;
            self.cur[0] += k * (nd[0] - self.cur[0]);
            self.cur[1] += k * (nd[1] - self.cur[1]);
        }
        if !self.started {
            self.delta = measured;
            self.started = true;
            self.averaged = 1;
            return HeadingUpdate::Started;
        }
        self.detect(gyro_norm, dt, g);
        let innovation = wrap(measured - self.delta);
        // A heading far outside what the heading's own uncertainty allows is
        // a disturbance too (a field that turns with the body keeps its norm
        // and dip); the gate widens as the uncertainty grows while rejecting.
        // One sample's heading is off by its own noise and by the tilt
        // error, which turns a field of dip θ by about tan θ times as much
        // about the vertical (a steep field, 72° in BROAD's lab: 3×).
        let gate = MAG_GATE_SIGMAS
            * MAG_GATE_SIGMAS
            * (heading_var + MAG_HEADING_NOISE * MAG_HEADING_NOISE + self.tan2_dip() * incl_var);
        let outlier = innovation * innovation > gate;
        let mut k = g.k_mag;
        if self.averaged > 0 {
            let mean = 1.0 / (f64::from(self.averaged) + 1.0);
            if mean > k {
                k = mean;
            }
        }
        // (An f32: seconds up to 10 in steps of a sample interval.)
        if self.proven_s < MAG_PROVEN_S as f32 {
            if self.disturbed {
                self.proven_s = 0.0;
            } else if gyro_norm >= MAG_NEW_MIN_GYRO {
                self.proven_s += dt as f32;
            }
            if self.averaged == 0 {
                k /= MAG_UNPROVEN_FACTOR;
            }
        }
        if self.disturbed || outlier {
            if self.rejected_s <= MAG_MAX_REJECTION_S {
                self.rejected_s += dt;
                return HeadingUpdate::Rejected;
            }
            k /= MAG_REJECTION_FACTOR;
        } else {
            self.rejected_s = (self.rejected_s - MAG_REJECTION_FACTOR * dt).max(0.0);
        }
        if self.averaged > 0 {
            self.averaged += 1;
            if 1.0 / (f64::from(self.averaged) + 1.0) <= g.k_mag {
                self.averaged = 0;
            }
        }
        if !self.disturbed && !outlier && gyro_norm >= MAG_DELAY_MIN_GYRO && dt > 0.0 {
            self.delay.update(wrap(raw - self.delta), slope, dt);
        }
        self.delta = wrap(self.delta + k * innovation);
        HeadingUpdate::Corrected(k)
    }

    fn detect(&mut self, gyro_norm: f64, dt: f64, g: &Gains) {
        if consistent(&self.cur, &self.reference) {
            self.undisturbed_s += dt;
            if self.undisturbed_s >= MAG_MIN_UNDISTURBED_S {
                self.disturbed = false;
            }
        } else {
            self.undisturbed_s = 0.0;
            self.disturbed = true;
        }
        if !self.disturbed {
            let k = g.k_mag_ref;
            self.reference[0] += k * (self.cur[0] - self.reference[0]);
            self.reference[1] += k * (self.cur[1] - self.reference[1]);
            self.candidate = self.cur;
            self.candidate_s = 0.0;
            return;
        }
        if consistent(&self.cur, &self.candidate) {
            let k = g.k_mag_ref;
            self.candidate[0] += k * (self.cur[0] - self.candidate[0]);
            self.candidate[1] += k * (self.cur[1] - self.candidate[1]);
            if gyro_norm >= MAG_NEW_MIN_GYRO {
                self.candidate_s += dt;
            }
        } else {
            self.candidate = self.cur;
            self.candidate_s = 0.0;
        }
        if self.candidate_s >= MAG_NEW_S {
            self.reference = self.candidate;
            self.candidate_s = 0.0;
            self.disturbed = false;
            self.undisturbed_s = MAG_MIN_UNDISTURBED_S;
            self.rejected_s = 0.0;
        }
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        w.push(self.delta);
        push_flag(w, self.started);
        w.extend_from_slice(&self.cur);
        w.extend_from_slice(&self.reference);
        w.extend_from_slice(&self.candidate);
        w.push(self.candidate_s);
        push_flag(w, self.disturbed);
        w.push(self.undisturbed_s);
        w.push(self.rejected_s);
    }

    pub(crate) fn load(r: &mut Reader<'_>) -> Option<Self> {
        Some(Self {
            delta: r.f64()?,
            started: r.flag()?,
            cur: [r.f64()?, r.f64()?],
            reference: [r.f64()?, r.f64()?],
            candidate: [r.f64()?, r.f64()?],
            candidate_s: r.f64()?,
            disturbed: r.flag()?,
            undisturbed_s: r.f64()?,
            rejected_s: r.f64()?,
            // Saved at the end of the filter's layout (see `Filter::load`).
            averaged: 0,
            proven_s: MAG_PROVEN_S as f32,
            delay: MagDelay::default(),
            tan2_dip: (i16::MIN, 0.0),
        })
    }
}
