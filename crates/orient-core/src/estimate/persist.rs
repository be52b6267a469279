//! The estimator's filter state as plain numbers ([`super::EstimatorState::filter`]):
//! a version tag, then each part's fields in a fixed order. Flags and counters
//! are stored exactly (0/1, integers < 2⁵³), so a restored estimator
//! continues bit for bit.

use crate::quat::{Quat, Vec3, quat};

/// First number of the layout; a vector that starts otherwise is foreign.
pub(crate) const LAYOUT_TAG: f64 = 1.0e6 + 1.0;

/// Reads the numbers back in the order they were written.
pub(crate) struct Reader<'a> {
    rest: &'a [f64],
}

impl<'a> Reader<'a> {
    pub(crate) fn new(v: &'a [f64]) -> Self {
        Self { rest: v }
    }

    pub(crate) fn f64(&mut self) -> Option<f64> {
        let (&x, rest) = self.rest.split_first()?;
        self.rest = rest;
        x.is_finite().then_some(x)
    }

    pub(crate) fn flag(&mut self) -> Option<bool> {
        match self.f64()? {
            0.0 => Some(false),
            1.0 => Some(true),
            _ => None,
        }
    }

    pub(crate) fn vec3(&mut self) -> Option<Vec3> {
        Some(Vec3::new(self.f64()?, self.f64()?, self.f64()?))
    }

    pub(crate) fn quat(&mut self) -> Option<Quat> {
        Some(quat(self.f64()?, self.f64()?, self.f64()?, self.f64()?))
    }

    /// True when every number was read.
    pub(crate) fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }
}

pub(crate) fn push_vec3(w: &mut Vec<f64>, v: &Vec3) {
    w.extend_from_slice(v.as_slice());
}

pub(crate) fn push_quat(w: &mut Vec<f64>, q: &Quat) {
    w.extend_from_slice(q.coords.as_slice());
}

pub(crate) fn push_flag(w: &mut Vec<f64>, b: bool) {
    w.push(f64::from(u8::from(b)));
}
