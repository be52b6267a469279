//! Gyro propagation: one attitude quaternion advanced sample by sample.
//!
//! Semantics are those of `shared/CONTRACT.md` ("Propagation semantics"):
//! - the first sample (after creation or after a gap) only sets the clock and
//!   the rate; the attitude is unchanged;
//! - each later sample `k` propagates from `t_{k−1}` to `t_k`;
//! - a step longer than `max_gap_s` is not integrated across: the attitude is
//!   held and the clock restarts at `t_k`;
//! - the quaternion is renormalised after every step and its sign is never
//!   flipped.
//!
//! The three integrators, for a body-frame rate (`q̇ = ½ q ⊗ (ω, 0)`):
//! - [`Integrator::Euler`] (eq. 5.15): `q ← normalise(q + ½ q ⊗ (ω_k, 0) dt)`;
//! - [`Integrator::Exp`] (eq. 5.16): `q ← q ⊗ exp(½ (ω_k, 0) dt)`, exact when the
//!   rate is held at `ω_k` over the interval;
//! - [`Integrator::Coning`] (default): the rate over `[t_{k−1}, t_k]` is the
//!   quadratic through the last three samples (`t_{k−2}, t_{k−1}, t_k`, any
//!   spacing; a straight line when only two are known), and the step's rotation
//!   vector is the second-order solution of Bortz's equation for that rate,
//!   `φ = θ(h) + ½ ∫₀ʰ θ(s) × ω(s) ds` with `θ(s) = ∫₀ˢ ω`, both integrals in
//!   closed form. The second term is the coning (non-commutativity) correction.
//!   The third-order Bortz terms cancel at leading order for this rate model
//!   (`½∫(φ−θ)×ω + (1/12)∫θ×(θ×ω) = O(h⁵)`), so the step is accurate to O(h⁴)
//!   locally. For a constant rate the fit is exact and `φ = ω h`, i.e. `exp`.
//!
//! For a world-frame rate (`q̇ = ½ (ω, 0) ⊗ q`) the increment multiplies on the
//! left and the coning term changes sign (`φ = θ − ½∫θ×ω`): the left-invariant
//! equation is the right-invariant one for `q*` with the rate negated.
//!
//! [`RateSample::Mean`] (contract v1.1, `rate_sample: mean`): a sample is the
//! mean rate over `(t_{k−1}, t_k]`, so `Δθ_k = ω_k h_k` is the interval's angle
//! increment. `euler` and `exp` are unchanged; `coning` takes the classic
//! two-increment coning correction (Savage) generalised to unequal intervals,
//! `φ_k = Δθ_k + c Δθ_{k−1} × Δθ_k`, `c = h_k² / (6 h_{k−1} (h_{k−1} + h_k))`
//! (1/12 for equal intervals; `−c` for a world-frame rate). It follows from
//! fitting the rate as the line whose interval means are `ω_{k−1}`, `ω_k` and
//! integrating `½∫θ×ω` over the newest interval. With no earlier increment
//! (after a start or a gap) `φ_k = Δθ_k`.

use crate::quat::{Quat, Vec3, conj, mul, normalize, quat, scale};
use crate::rotation::{from_rotation_vector, rotate};

/// How a step from `t_{k−1}` to `t_k` is integrated (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Integrator {
    /// First order, eq. 5.15, then renormalised.
    Euler,
    /// Exponential map of the newest rate, eq. 5.16.
    Exp,
    /// Quadratic rate quadrature with the coning correction (the default).
    #[default]
    Coning,
}

/// The frame the gyro rate is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum GyroFrame {
    /// Rate of the body relative to the world, in body coordinates (a strapdown
    /// gyro): the increment multiplies on the right.
    #[default]
    Body,
    /// The same rate in world coordinates: the increment multiplies on the left.
    World,
}

/// What a gyro sample is (contract v1.1: `rate_sample`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum RateSample {
    /// The rate at the instant `t_k` (the v1 semantics).
    #[default]
    Instant,
    /// The mean rate over `(t_{k−1}, t_k]` (most MEMS gyros with a digital low-pass).
    Mean,
}

/// What one [`Propagator::step`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepOutcome {
    /// First sample since creation: clock and rate set, attitude unchanged.
    Started,
    /// The attitude was propagated over the interval.
    Integrated,
    /// The interval exceeded `max_gap_s`: attitude held, clock restarted.
    Gap,
}

/// A step was refused; the propagator is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StepError {
    /// `t_ns` is not after the previous sample's time.
    NotAfter {
        /// The refused time.
        t_ns: u64,
        /// The previous sample's time.
        prev_t_ns: u64,
    },
}

/// One rate sample kept for the quadrature: time and rate in the gyro frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    /// Sample time, ns.
    pub t_ns: u64,
    /// Rate in the gyro's frame, rad/s.
    pub rate: Vec3,
}

/// Static settings of a [`Propagator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropagatorConfig {
    /// Which integrator steps the attitude.
    pub integrator: Integrator,
    /// Which frame the rates are in.
    pub frame: GyroFrame,
    /// An interval longer than this (ns) is a gap: not integrated across.
    pub max_gap_ns: u64,
}

/// The complete dynamic state of a [`Propagator`], as plain data, so that an
/// adapter can persist it and restore a propagator that continues bit-for-bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropagatorState {
    /// Attitude (body → world), unit norm.
    pub q: Quat,
    /// The last (up to three) samples since the clock (re)started, oldest first;
    /// `knots[..len]` are valid.
    pub knots: [Knot; 3],
    /// How many of `knots` are valid (0 before the first sample).
    pub len: u8,
}

/// Advances one attitude from a stream of gyro samples (see the module docs).
///
/// Memory: 136 bytes of state, no heap.
#[derive(Debug, Clone, PartialEq)]
pub struct Propagator {
    config: PropagatorConfig,
    state: PropagatorState,
    /// The slope of the newest interval (`knots[len−2] → knots[len−1]`), when
    /// `len ≥ 2`: derived from the knots (so not part of the state), cached so
    /// that each interval's slope is computed once.
    last_slope: Option<Slope>,
}

const ZERO_KNOT: Knot = Knot {
    t_ns: 0,
    rate: Vec3::new(0.0, 0.0, 0.0),
};

/// The rate model over the newest interval: `ω(s) = a + b s + c s²` for
/// `s ∈ [0, h]` seconds after `t_{k−1}`.
#[derive(Debug, Clone, Copy)]
struct RatePoly {
    a: Vec3,
    b: Vec3,
    c: Vec3,
    h: f64,
}

impl RatePoly {
    /// Quadratic through `(−h1, ω0), (0, ω1), (h, ω2)`, or a line through the
    /// last two when `prev2` is `None`.
    #[inline]
    fn fit(prev2: Option<&Knot>, prev1: &Knot, new: &Knot) -> Self {
        let prev = prev2.map(|k0| Slope::between(k0, prev1));
        Self::fit_with(prev.as_ref(), &Slope::between(prev1, new), prev1)
    }

    /// The same fit from the two intervals' slopes (`prev`: from `t_{k−2}` to
    /// `t_{k−1}`, if known; `last`: from `t_{k−1}` to `t_k`), so that a
    /// propagator computes each interval's slope — and its one division — once.
    #[inline]
    fn fit_with(prev: Option<&Slope>, last: &Slope, prev1: &Knot) -> Self {
        let (a, h, d2) = (prev1.rate, last.h, last.d); // d2 = b + c h
        match prev {
            Some(p) => {
                // p.d = b − c h1
                let c = (d2 - p.d) * (1.0 / (p.h + h));
                Self {
                    a,
                    b: d2 - c * h,
                    c,
                    h,
                }
            }
            None => Self {
                a,
                b: d2,
                c: Vec3::zeros(),
                h,
            },
        }
    }

    /// `θ(h) = ∫₀ʰ ω = a h + b h²/2 + c h³/3`.
    #[inline]
    fn increment(&self) -> Vec3 {
        let h = self.h;
        (self.a + (self.b * 0.5 + self.c * (h * (1.0 / 3.0))) * h) * h
    }

    /// `∫₀ʰ θ(s) × ω(s) ds = a×b h³/6 + a×c h⁴/6 + b×c h⁵/30` (expand
    /// `θ × ω` term by term; `x × x = 0` removes the rest).
    #[inline]
    fn coning(&self) -> Vec3 {
        // Constants as products: a division by 6 or 30 is as slow as any other.
        let h = self.h;
        let h3 = h * h * h;
        (self.a.cross(&self.b) + self.a.cross(&self.c) * h) * (h3 * (1.0 / 6.0))
            + self.b.cross(&self.c) * (h3 * h * h * (1.0 / 30.0))
    }

    /// `ω'(h) = b + 2 c h`: the rate's derivative at the newest sample.
    #[inline]
    fn derivative_at_end(&self) -> Vec3 {
        self.b + self.c * (2.0 * self.h)
    }
}

/// One interval's length (s) and mean rate change `(ω_end − ω_start)/h`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slope {
    h: f64,
    d: Vec3,
}

impl Slope {
    #[inline]
    fn between(from: &Knot, to: &Knot) -> Self {
        let h = ns_to_s(to.t_ns - from.t_ns);
        Self {
            h,
            d: (to.rate - from.rate) * (1.0 / h),
        }
    }
}

#[inline]
fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

impl Propagator {
    /// A propagator at attitude `q0` (normalised here; a zero or non-finite
    /// `q0` falls back to the identity — validate before calling).
    #[must_use]
    pub fn new(q0: Quat, config: PropagatorConfig) -> Self {
        Self {
            config,
            state: PropagatorState {
                q: normalize(&q0).unwrap_or_else(crate::quat::identity),
                knots: [ZERO_KNOT; 3],
                len: 0,
            },
            last_slope: None,
        }
    }

    /// Rebuilds a propagator from saved state (see [`PropagatorState`]).
    #[must_use]
    pub fn restore(config: PropagatorConfig, state: PropagatorState) -> Self {
        let mut state = state;
        state.len = state.len.min(3);
        let n = usize::from(state.len);
        let last_slope = (n >= 2).then(|| Slope::between(&state.knots[n - 2], &state.knots[n - 1]));
        Self {
            config,
            state,
            last_slope,
        }
    }

    /// The current dynamic state, as plain data.
    #[must_use]
    pub fn state(&self) -> &PropagatorState {
        &self.state
    }

    /// The static settings.
    #[must_use]
    pub fn config(&self) -> &PropagatorConfig {
        &self.config
    }

    /// The attitude (body → world), unit norm.
    #[must_use]
    pub fn attitude(&self) -> Quat {
        self.state.q
    }

    /// The newest sample's time, or `None` before the first sample.
    #[must_use]
    pub fn last_t_ns(&self) -> Option<u64> {
        self.newest().map(|k| k.t_ns)
    }

    fn newest(&self) -> Option<&Knot> {
        self.state
            .knots
            .get(usize::from(self.state.len).wrapping_sub(1))
    }

    /// The body's angular velocity at the newest sample, in body coordinates
    /// (rad/s); zero before the first sample.
    #[must_use]
    pub fn body_rate(&self) -> Vec3 {
        match (self.newest(), self.config.frame) {
            (None, _) => Vec3::zeros(),
            (Some(k), GyroFrame::Body) => k.rate,
            (Some(k), GyroFrame::World) => rotate(&conj(&self.state.q), &k.rate),
        }
    }

    /// The derivative of the body rate at the newest sample, in body
    /// coordinates (rad/s²): the derivative of the rate model of the last
    /// interval (quadratic through three samples, a line through two), so it is
    /// exact for a rate that changes linearly (or quadratically) in time. Zero
    /// until two samples follow the last clock start.
    ///
    /// For a world-frame rate, `ω_b = Rᵀ ω_w` gives
    /// `ω̇_b = Rᵀ ω̇_w + Ṙᵀ ω_w = Rᵀ ω̇_w − ω_b × ω_b = Rᵀ ω̇_w`.
    #[must_use]
    pub fn body_angular_acceleration(&self) -> Vec3 {
        let s = &self.state;
        let d = match s.len {
            0 | 1 => return Vec3::zeros(),
            2 => RatePoly::fit(None, &s.knots[0], &s.knots[1]).derivative_at_end(),
            _ => RatePoly::fit(Some(&s.knots[0]), &s.knots[1], &s.knots[2]).derivative_at_end(),
        };
        match self.config.frame {
            GyroFrame::Body => d,
            GyroFrame::World => rotate(&conj(&s.q), &d),
        }
    }

    /// Checks that a sample at `t_ns` would be accepted, without changing anything.
    pub fn check(&self, t_ns: u64) -> Result<(), StepError> {
        match self.last_t_ns() {
            Some(prev) if t_ns <= prev => Err(StepError::NotAfter {
                t_ns,
                prev_t_ns: prev,
            }),
            _ => Ok(()),
        }
    }

    /// Applies one sample: rate `rate` (rad/s, in the configured frame) at `t_ns`,
    /// an instant rate (v1). On error nothing changes.
    #[inline]
    pub fn step(&mut self, t_ns: u64, rate: Vec3) -> Result<StepOutcome, StepError> {
        self.step_sampled(t_ns, rate, RateSample::Instant)
    }

    /// [`Propagator::step`] for a rate that is `sample` (an instant or an
    /// interval mean; see the module docs). On error nothing changes.
    #[inline]
    pub fn step_sampled(
        &mut self,
        t_ns: u64,
        rate: Vec3,
        sample: RateSample,
    ) -> Result<StepOutcome, StepError> {
        let new = Knot { t_ns, rate };
        let s = &mut self.state;
        let len = usize::from(s.len).min(3);
        if len == 0 {
            s.knots[0] = new;
            s.len = 1;
            self.last_slope = None;
            return Ok(StepOutcome::Started);
        }
        let prev1 = s.knots[len - 1];
        if t_ns <= prev1.t_ns {
            return Err(StepError::NotAfter {
                t_ns,
                prev_t_ns: prev1.t_ns,
            });
        }
        if t_ns - prev1.t_ns > self.config.max_gap_ns {
            s.knots[0] = new;
            s.len = 1;
            self.last_slope = None;
            return Ok(StepOutcome::Gap);
        }
        if sample == RateSample::Mean && self.config.integrator == Integrator::Coning {
            let prev0 = (len >= 2).then(|| s.knots[len - 2]);
            s.q = advance_mean_coning(&s.q, prev0.as_ref(), &prev1, &new, self.config.frame);
            // The instant fit's cached slope is not used in this mode.
            self.last_slope = None;
        } else {
            // Only the coning fit uses the slopes; the other integrators skip the division.
            let slope = (self.config.integrator == Integrator::Coning)
                .then(|| Slope::between(&prev1, &new));
            s.q = advance(
                &s.q,
                self.last_slope.as_ref(),
                slope.as_ref(),
                &prev1,
                &new,
                &self.config,
            );
            self.last_slope = slope;
        }
        if len == 3 {
            s.knots[0] = s.knots[1];
            s.knots[1] = s.knots[2];
            s.knots[2] = new;
        } else {
            s.knots[len] = new;
            s.len += 1;
        }
        Ok(StepOutcome::Integrated)
    }
}

/// One integration step from `prev1` to `new` (see the module docs).
///
/// Every integrator's step is a rotation `dq` that depends on the rates
/// alone, so it is computed as a unit quaternion first, off the `q_k → q_{k+1}`
/// dependency chain: for `euler`, `q + ½ q ⊗ (ω, 0) dt = q ⊗ (1 + ½(ω, 0) dt)`
/// and `normalise(q ⊗ d) = q ⊗ d/‖d‖` for a unit `q`, so eq. 5.15 with its
/// renormalisation is `q ⊗ d̂`. What is left to renormalise is rounding, and
/// `q_k`'s own (a few ulps): its Newton factor `(3 − ‖q_k‖²)/2` is computed
/// alongside the product and applied to it, so the chain is one product and
/// one scaling ([`renormalized_product`]).
#[inline]
fn advance(
    q: &Quat,
    prev_slope: Option<&Slope>,
    slope: Option<&Slope>,
    prev1: &Knot,
    new: &Knot,
    cfg: &PropagatorConfig,
) -> Quat {
    let dq = match cfg.integrator {
        Integrator::Euler => {
            let h = new.rate * (0.5 * ns_to_s(new.t_ns - prev1.t_ns));
            let inv = 1.0 / (1.0 + h.norm_squared()).sqrt();
            quat(h.x * inv, h.y * inv, h.z * inv, inv)
        }
        Integrator::Exp => {
            let dt = ns_to_s(new.t_ns - prev1.t_ns);
            from_rotation_vector(&(new.rate * dt))
        }
        Integrator::Coning => {
            let slope = slope.copied().unwrap_or_else(|| Slope::between(prev1, new));
            let p = RatePoly::fit_with(prev_slope, &slope, prev1);
            let phi = match cfg.frame {
                GyroFrame::Body => p.increment() + p.coning() * 0.5,
                GyroFrame::World => p.increment() - p.coning() * 0.5,
            };
            from_rotation_vector(&phi)
        }
    };
    renormalized_product(q, &dq, cfg.frame).unwrap_or(*q)
}

/// One `coning` step for mean-rate samples: `φ_k = Δθ_k ± c Δθ_{k−1} × Δθ_k`
/// (see the module docs); `prev0` is the sample before `prev1`, if any since
/// the clock (re)started.
#[inline]
fn advance_mean_coning(
    q: &Quat,
    prev0: Option<&Knot>,
    prev1: &Knot,
    new: &Knot,
    frame: GyroFrame,
) -> Quat {
    let h = ns_to_s(new.t_ns - prev1.t_ns);
    let d = new.rate * h;
    let phi = match prev0 {
        Some(k0) => {
            let h0 = ns_to_s(prev1.t_ns - k0.t_ns);
            let c = h * h / (6.0 * h0 * (h0 + h));
            let corr = (prev1.rate * h0).cross(&d) * c;
            match frame {
                GyroFrame::Body => d + corr,
                GyroFrame::World => d - corr,
            }
        }
        None => d,
    };
    renormalized_product(q, &from_rotation_vector(&phi), frame).unwrap_or(*q)
}

/// `normalise(q ⊗ dq)` (or `dq ⊗ q`) for a unit `dq`.
///
/// `‖q ⊗ dq‖ = ‖q‖ ‖dq‖`, so the product's norm error is `q`'s plus `dq`'s
/// and the product's rounding, all a few ulps: one Newton step for `1/√x`
/// with `q`'s squared norm, `(3 − ‖q‖²)/2`, takes `q`'s error out (leaving
/// `≈ −¾ε²`, nothing for |ε| < 1e-8), and it is computed in parallel with the
/// product instead of after it. Should `q` ever be further off (it never is:
/// it is normalised on creation and after every step), the exact `q / √‖q‖²`.
/// `None` for a zero or non-finite result (the attitude is then held).
#[inline]
fn renormalized_product(q: &Quat, dq: &Quat, frame: GyroFrame) -> Option<Quat> {
    let n2 = q.coords.norm_squared();
    let next = compose(q, dq, frame);
    let next = if (n2 - 1.0).abs() < 1e-8 {
        scale(1.5 - 0.5 * n2, &next)
    } else {
        normalize(&next)?
    };
    next.coords.iter().all(|x| x.is_finite()).then_some(next)
}

#[inline]
fn compose(q: &Quat, dq: &Quat, frame: GyroFrame) -> Quat {
    match frame {
        GyroFrame::Body => mul(q, dq),
        GyroFrame::World => mul(dq, q),
    }
}

/// Integrates a whole sequence of `(t_ns, rate)` samples from `q0` and returns
/// the final attitude; the first sample only sets the clock. A convenience for
/// tests and offline evaluation; samples whose time is not increasing are
/// skipped.
#[must_use]
pub fn integrate(q0: Quat, config: PropagatorConfig, samples: &[(u64, Vec3)]) -> Quat {
    let mut p = Propagator::new(q0, config);
    for &(t, w) in samples {
        let _ = p.step(t, w);
    }
    p.attitude()
}
