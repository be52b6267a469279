//! Second-order Butterworth low-pass of a 3-vector for variable sample
//! intervals (bilinear transform with pre-warping, coefficients per interval;
//! cutoff `√2 / (2π τ)` for a time constant `τ`, as VQF defines it).

use crate::quat::Vec3;
use std::f64::consts::{PI, SQRT_2};
use std::ops::{Add, Mul, Sub};

/// One interval's coefficients (`b1 = 2 b0`, `b2 = b0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ButterCoef {
    b0: f64,
    a1: f64,
    a2: f64,
    /// The interval is longer than the filter's memory: restart at the input.
    reset: bool,
}

impl ButterCoef {
    pub(crate) fn new(tau: f64, dt: f64) -> Self {
        let fc = SQRT_2 / (2.0 * PI * tau);
        let w = PI * fc * dt;
        if !w.is_finite() || w <= 0.0 || w >= 1.2 {
            return Self {
                b0: 1.0,
                a1: 0.0,
                a2: 0.0,
                reset: true,
            };
        }
        let k = w.tan();
        let norm = 1.0 / (1.0 + SQRT_2 * k + k * k);
        Self {
            b0: k * k * norm,
            a1: 2.0 * (k * k - 1.0) * norm,
            a2: (1.0 - SQRT_2 * k + k * k) * norm,
            reset: false,
        }
    }
}

impl ButterCoef {
    /// The state `(s1, s2)` of a filter that has seen `x` forever (y = x):
    /// s1 = (b1 + b2 − a1 − a2) x, s2 = (b2 − a2) x.
    fn settled<T: Copy + Mul<f64, Output = T>>(&self, x: T) -> (T, T) {
        (
            x * (3.0 * self.b0 - self.a1 - self.a2),
            x * (self.b0 - self.a2),
        )
    }

    /// One step of the filter (direct form II transposed) on `x` with
    /// state `(s1, s2)`; returns the output.
    #[inline]
    fn advance<T>(&self, x: T, s1: &mut T, s2: &mut T) -> T
    where
        T: Copy + Mul<f64, Output = T> + Add<Output = T> + Sub<Output = T>,
    {
        let y = x * self.b0 + *s1;
        *s1 = x * (2.0 * self.b0) - y * self.a1 + *s2;
        *s2 = x * self.b0 - y * self.a2;
        y
    }
}

/// The same filter on `N` scalars at once, without a stored output (the
/// bias's motion measurement: [`super::bias::MotionLp`]). A filter that is
/// not yet running is `None` where it is held: it starts settled on its first
/// input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LowPassN<const N: usize> {
    s1: [f64; N],
    s2: [f64; N],
}

impl<const N: usize> LowPassN<N> {
    /// Filters one sample with `filter` (`None`: start settled on `x`);
    /// returns the output. An interval longer than the filter's memory
    /// restarts it at `x`.
    #[inline]
    pub(crate) fn step(filter: &mut Option<Self>, x: &[f64; N], c: &ButterCoef) -> [f64; N] {
        if c.reset {
            *filter = None;
            return *x;
        }
        let f = filter.get_or_insert_with(|| Self {
            s1: x.map(|x| c.settled(x).0),
            s2: x.map(|x| c.settled(x).1),
        });
        let mut y = [0.0; N];
        for i in 0..N {
            y[i] = c.advance(x[i], &mut f.s1[i], &mut f.s2[i]);
        }
        y
    }

    pub(crate) fn save(filter: &Option<Self>, w: &mut Vec<f64>) {
        super::persist::push_flag(w, filter.is_some());
        let f = filter.unwrap_or(Self {
            s1: [0.0; N],
            s2: [0.0; N],
        });
        w.extend_from_slice(&f.s1);
        w.extend_from_slice(&f.s2);
    }

    pub(crate) fn load(r: &mut super::persist::Reader<'_>) -> Option<Option<Self>> {
        let running = r.flag()?;
        let mut f = Self {
            s1: [0.0; N],
            s2: [0.0; N],
        };
        for x in f.s1.iter_mut().chain(f.s2.iter_mut()) {
            // (Not finite: `None`, a foreign state.)
            *x = r.f64()?;
        }
        Some(running.then_some(f))
    }
}

/// The filter's state (direct form II transposed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LowPass {
    s1: Vec3,
    s2: Vec3,
    out: Vec3,
    /// The state is to be settled on `out` with the next interval's
    /// coefficients (after a start or a reset).
    fresh: bool,
}

impl LowPass {
    /// A filter that starts at steady state on `x`.
    pub(crate) fn at(x: Vec3) -> Self {
        Self {
            s1: Vec3::zeros(),
            s2: Vec3::zeros(),
            out: x,
            fresh: true,
        }
    }

    /// Filters one sample; returns the output.
    #[inline]
    pub(crate) fn step(&mut self, x: Vec3, c: &ButterCoef) -> Vec3 {
        if c.reset {
            *self = Self::at(x);
            return x;
        }
        if self.fresh {
            (self.s1, self.s2) = c.settled(self.out);
            self.fresh = false;
        }
        let y = c.advance(x, &mut self.s1, &mut self.s2);
        self.out = y;
        y
    }

    /// The last output.
    pub(crate) fn out(&self) -> Vec3 {
        self.out
    }

    pub(crate) fn save(&self, w: &mut Vec<f64>) {
        for v in [self.s1, self.s2, self.out] {
            w.extend_from_slice(v.as_slice());
        }
        w.push(f64::from(u8::from(self.fresh)));
    }

    pub(crate) fn load(r: &mut super::persist::Reader<'_>) -> Option<Self> {
        Some(Self {
            s1: r.vec3()?,
            s2: r.vec3()?,
            out: r.vec3()?,
            fresh: r.flag()?,
        })
    }
}
