//! Rest detection (after VQF): the gyro (and, for `imu`/`marg`, the
//! accelerometer) stays close to its own low-pass, and the low-passed gyro
//! close to the bias, for [`REST_MIN_S`] without a break.

use super::lowpass::LowPass;
use super::params::{Gains, REST_ACC_M_S2, REST_GYRO_RAD_S, REST_MIN_S};
use super::persist::{Reader, push_flag};
use crate::quat::Vec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rest {
    gyro_lp: Option<LowPass>,
    acc_lp: Option<LowPass>,
    /// The accelerometer's condition at its last sample.
    acc_still: bool,
    /// How long the conditions have held (s).
    still_s: f64,
}

impl Rest {
    pub(crate) fn new() -> Self {
        Self {
            gyro_lp: None,
            acc_lp: None,
            acc_still: true,
            still_s: 0.0,
        }
    }

    /// Forgets the filters (after a gap): rest must be seen anew.
    pub(crate) fn restart(&mut self) {
        *self = Self::new();
    }

    /// Rest detected at the newest sample.
    pub(crate) fn is_rest(&self) -> bool {
        self.still_s >= REST_MIN_S
    }

    /// The low-passed raw gyro (the rest measurement of the bias).
    pub(crate) fn gyro_lp(&self) -> Option<Vec3> {
        self.gyro_lp.map(|f| f.out())
    }

    /// One sample: raw gyro, accelerometer (for `imu`/`marg`), the bias the
    /// gyro is compared with, the interval (s; 0 for the first sample).
    pub(crate) fn step(&mut self, gyro: Vec3, acc: Option<Vec3>, bias: Vec3, dt: f64, g: &Gains) {
        let th2 = REST_GYRO_RAD_S * REST_GYRO_RAD_S;
        let gyro_still = match self.gyro_lp.as_mut() {
            None => {
                self.gyro_lp = Some(LowPass::at(gyro));
                (gyro - bias).amax() < REST_GYRO_RAD_S
            }
            Some(f) => {
                let lp = f.step(gyro, &g.rest_lp);
                (gyro - lp).norm_squared() < th2 && (lp - bias).amax() < REST_GYRO_RAD_S
            }
        };
        if let Some(a) = acc {
            self.acc_still = match self.acc_lp.as_mut() {
                None => {
                    self.acc_lp = Some(LowPass::at(a));
                    true
                }
                Some(f) => {
                    let lp = f.step(a, &g.rest_lp);
                    (a - lp).norm_squared() < REST_ACC_M_S2 * REST_ACC_M_S2
                }
            };
        }
        if gyro_still && self.acc_still {
            self.still_s += dt;
        } else {
            self.still_s = 0.0;
        }
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        for f in [&self.gyro_lp, &self.acc_lp] {
            push_flag(w, f.is_some());
            f.unwrap_or_else(|| LowPass::at(Vec3::zeros())).save(w);
        }
        push_flag(w, self.acc_still);
        w.push(self.still_s);
    }

    pub(crate) fn load(r: &mut Reader<'_>) -> Option<Self> {
        let mut lp = || -> Option<Option<LowPass>> {
            let some = r.flag()?;
            let f = LowPass::load(r)?;
            Some(some.then_some(f))
        };
        let gyro_lp = lp()?;
        let acc_lp = lp()?;
        Some(Self {
            gyro_lp,
            acc_lp,
            acc_still: r.flag()?,
            still_s: r.f64()?,
        })
    }
}
