//! The estimator's fixed parameters (one set for every stream: tuned for the
//! physics of MEMS IMUs, never per recording) and the per-interval gains
//! derived from them, cached per sample interval.

use super::lowpass::ButterCoef;
use std::f64::consts::PI;

const DEG: f64 = PI / 180.0;

/// Time constant of the accelerometer low-pass in the almost-inertial frame (s):
/// inclination follows the low-passed gravity direction (VQF's `tauAcc`).
pub(crate) const TAU_ACC_S: f64 = 3.0;
/// Time constant of the heading correction towards the magnetometer (s) (VQF's `tauMag`).
pub(crate) const TAU_MAG_S: f64 = 9.0;

/// Rest detection: low-pass of gyro and accelerometer (s).
pub(crate) const REST_TAU_S: f64 = 0.5;
/// Rest: largest deviation of the gyro from its low-pass, and of the low-passed
/// gyro from the configured bias (rad/s).
pub(crate) const REST_GYRO_RAD_S: f64 = 2.0 * DEG;
/// Rest: largest deviation of the accelerometer from its low-pass (m/s²).
pub(crate) const REST_ACC_M_S2: f64 = 0.5;
/// Rest: how long the conditions must hold (s).
pub(crate) const REST_MIN_S: f64 = 1.5;

/// Bias: start standard deviation (rad/s).
pub(crate) const BIAS_SIGMA_INIT: f64 = 0.5 * DEG;
/// Bias: random walk (rad/s per √s): (0.1 °/s)² forgotten over 100 s.
pub(crate) const BIAS_WALK_VAR_PER_S: f64 = (0.1 * DEG) * (0.1 * DEG) / 1000.0;
/// Bias: per-sample noise of the rest measurement (the low-passed gyro), rad/s.
pub(crate) const BIAS_REST_NOISE: f64 = 0.6 * DEG;
/// Bias: per-sample noise of the motion measurement (the inclination
/// correction's rate), rad/s.
pub(crate) const BIAS_MOTION_NOISE: f64 = 3.0 * DEG;
/// Bias: a motion innovation is clipped to this (rad/s).
pub(crate) const BIAS_CLIP: f64 = 2.0 * DEG;

/// Magnetometer: low-pass of the current norm and dip (s).
pub(crate) const MAG_CURRENT_TAU_S: f64 = 0.05;
/// Magnetometer: low-pass of the reference norm and dip while undisturbed (s).
pub(crate) const MAG_REF_TAU_S: f64 = 20.0;
/// Magnetometer: a relative norm change above this is a disturbance.
pub(crate) const MAG_NORM_TH: f64 = 0.1;
/// Magnetometer: a dip change above this is a disturbance (rad).
pub(crate) const MAG_DIP_TH: f64 = 10.0 * DEG;
/// Magnetometer: a heading innovation beyond this many standard deviations
/// (of the heading estimate and one sample's heading) is rejected.
pub(crate) const MAG_GATE_SIGMAS: f64 = 3.0;
/// Magnetometer: the spread of one sample's heading (rad).
pub(crate) const MAG_HEADING_NOISE: f64 = 2.0 * DEG;
/// Magnetometer: a disturbance ends after this long undisturbed (s).
pub(crate) const MAG_MIN_UNDISTURBED_S: f64 = 0.5;
/// Magnetometer: a new steady field is taken as the reference after this much
/// time moving (gyro above [`MAG_NEW_MIN_GYRO`]) while it stays consistent (s).
pub(crate) const MAG_NEW_S: f64 = 20.0;
/// Magnetometer: the rate that counts as moving for [`MAG_NEW_S`] (rad/s).
pub(crate) const MAG_NEW_MIN_GYRO: f64 = 20.0 * DEG;
/// Magnetometer: the start field is trusted in full once it has held this
/// long while the body moved (s): seen from one orientation only, a field
/// cannot be told from a local disturbance (VQF waits 5 s of motion before
/// it takes a start field as its reference).
pub(crate) const MAG_PROVEN_S: f64 = 10.0;
/// Magnetometer: the heading gain's divisor until then.
pub(crate) const MAG_UNPROVEN_FACTOR: f64 = 2.0;
/// Magnetometer: the longest stretch without heading correction during a
/// disturbance (s); after it the heading is corrected at a reduced gain.
pub(crate) const MAG_MAX_REJECTION_S: f64 = 60.0;
/// Magnetometer: the gain divisor after [`MAG_MAX_REJECTION_S`], and how much
/// faster the rejection budget refills while undisturbed.
pub(crate) const MAG_REJECTION_FACTOR: f64 = 2.0;

/// Magnetometer delay: the estimate remembers this much time of accepted
/// samples in motion (s).
pub(crate) const MAG_DELAY_MEMORY_S: f64 = 60.0;
/// Magnetometer delay: the fit uses the innovation's and the slope's
/// deviations from their low-pass over this long (s).
pub(crate) const MAG_DELAY_MEAN_S: f64 = 3.0;
/// Magnetometer delay: samples count from this rate on (rad/s).
pub(crate) const MAG_DELAY_MIN_GYRO: f64 = 30.0 * DEG;
/// Magnetometer delay: prior weight towards 0, as Σ slope² dt ((rad/s)² s:
/// two seconds of the field's heading turning at 1 rad/s).
pub(crate) const MAG_DELAY_PRIOR: f64 = 2.0;
/// Magnetometer delay: the largest delay (either way) estimated (s).
pub(crate) const MAG_DELAY_MAX_S: f64 = 0.05;
/// Magnetometer delay: the largest turn the field is moved forward by (rad;
/// the move is first order in it).
pub(crate) const MAG_DELAY_MAX_TURN: f64 = 0.3;

/// Hard iron: the sphere fit forgets per angle turned (rad; two turns): a
/// magnet put on (or taken off) is followed within about this much turning.
pub(crate) const HARD_IRON_TURN_RAD: f64 = 4.0 * PI;
/// Hard iron: the smallest offset applied, relative to the field's norm (a
/// residual calibration error below it is left alone).
pub(crate) const HARD_IRON_MIN: f64 = 0.1;
/// Hard iron: the fit's residual must be at most this fraction of the
/// variation of `|m|²` about its mean (the sphere explains the rest).
pub(crate) const HARD_IRON_FIT: f64 = 0.25;
/// Hard iron: ridge towards `b = 0`, relative to the samples' weight.
pub(crate) const HARD_IRON_RIDGE: f64 = 0.01;
/// Hard iron: how often the fit is solved (s).
pub(crate) const HARD_IRON_SOLVE_S: f64 = 0.1;

/// Covariance: gyro noise density (rad/s/√Hz).
pub(crate) const GYRO_NOISE: f64 = 0.01 * DEG;
/// Covariance: the rate-proportional errors that do not cancel when a
/// rotation reverses (relative: the attitude drifts by this fraction of the
/// angle turned): sample timing, integration in fast rotation, the rest of
/// the gyro's axis errors.
pub(crate) const GYRO_RATE_ERR: f64 = 0.0005;
/// Covariance: the gyro's scale-factor error per axis (relative, one sigma;
/// a calibrated MEMS gyro's residual, 0.1–0.5 %): its error follows each
/// axis's signed rotation (see `covariance.rs`).
pub(crate) const GYRO_SCALE_SIGMA: f64 = 0.002;
/// Covariance: floor of the inclination error from the accelerometer (rad):
/// calibration and misalignment.
pub(crate) const INCL_FLOOR: f64 = 0.25 * DEG;
/// Covariance: the inclination error per m/s² of low-passed linear
/// acceleration (`| |a| − g |`, low-passed over [`TAU_ACC_S`], `g` the
/// accelerometer's own gravity: [`ACC_NORM_TAU_S`]), rad per m/s².
pub(crate) const INCL_PER_LIN_ACC: f64 = 1.0 / 9.81;
/// Covariance: the accelerometer's own gravity (its scale and the local
/// gravity: BROAD's sensors read 9.82–9.91 m/s² at rest) is the norm of
/// the low-passed specific force, low-passed over this long (s): a constant
/// offset of the norm is calibration, not linear acceleration.
pub(crate) const ACC_NORM_TAU_S: f64 = 60.0;
/// Covariance: floor of the heading error from the magnetometer (rad): field
/// inhomogeneity, soft iron.
pub(crate) const HEADING_FLOOR: f64 = 0.8 * DEG;
/// Covariance: inclination uncertainty taken from one accelerometer sample (rad).
pub(crate) const INCL_INIT: f64 = 3.0 * DEG;
/// Covariance: heading uncertainty taken from one magnetometer sample (rad).
pub(crate) const HEADING_INIT: f64 = 6.0 * DEG;
/// Covariance: no variance exceeds this (rad²): an angle error is at most π.
pub(crate) const VAR_MAX: f64 = PI * PI;

/// Everything that depends on the sample interval, computed once per interval
/// length (recomputed when it changes by more than 0.1 %; the cache key is the
/// interval it was computed for, so a restored estimator recomputes the same).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gains {
    /// The interval these are for (s); 0 before the first.
    pub dt: f64,
    pub acc_lp: ButterCoef,
    pub rest_lp: ButterCoef,
    /// First-order gains `1 − exp(−dt/τ)`.
    pub k_acc: f64,
    pub k_acc_norm: f64,
    pub k_mag: f64,
    pub k_mag_current: f64,
    pub k_mag_ref: f64,
}

impl Gains {
    pub(crate) fn new(dt: f64) -> Self {
        let k = |tau: f64| -(-dt / tau).exp_m1();
        Self {
            dt,
            acc_lp: ButterCoef::new(TAU_ACC_S, dt),
            rest_lp: ButterCoef::new(REST_TAU_S, dt),
            k_acc: k(TAU_ACC_S),
            k_acc_norm: k(ACC_NORM_TAU_S),
            k_mag: k(TAU_MAG_S),
            k_mag_current: k(MAG_CURRENT_TAU_S),
            k_mag_ref: k(MAG_REF_TAU_S),
        }
    }

    /// Whether these serve for `dt` (within 0.1 % of the interval they were
    /// computed for); otherwise [`Gains::new`] is computed for it.
    pub(crate) fn covers(&self, dt: f64) -> bool {
        (dt - self.dt).abs() <= 1e-3 * self.dt
    }
}
