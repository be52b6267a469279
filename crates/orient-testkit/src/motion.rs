//! Analytic trajectories with closed-form body rates, a small deterministic
//! PRNG and jittered sample times.

use orient_core::quat::{Quat, Vec3, conj, mul, quat, vector_part};

/// `Rz(a)` as a unit quaternion.
pub fn qz(a: f64) -> Quat {
    let (s, c) = (0.5 * a).sin_cos();
    quat(0.0, 0.0, s, c)
}

/// `Rx(a)` as a unit quaternion.
pub fn qx(a: f64) -> Quat {
    let (s, c) = (0.5 * a).sin_cos();
    quat(s, 0.0, 0.0, c)
}

/// The coning motion `q(t) = Rz(Ωt) · Rx(β) · Rz(−Ωt)`.
pub fn coning_attitude(omega: f64, beta: f64, t: f64) -> Quat {
    mul(&mul(&qz(omega * t), &qx(beta)), &qz(-omega * t))
}

/// Its body rate in closed form. With `A = qz(Ωt)`, `B = qx(β)`, `e = (0,0,Ω)`:
/// `q* q̇ = ½ (A B* e B A* − e)`, so
/// `ω_b = Rz(Ωt) Rx(−β) Ω ẑ − Ω ẑ = Ω (−sinβ sinΩt, sinβ cosΩt, cosβ − 1)`.
pub fn coning_body_rate(omega: f64, beta: f64, t: f64) -> Vec3 {
    let (sb, cb) = beta.sin_cos();
    let (st, ct) = (omega * t).sin_cos();
    Vec3::new(-sb * st, sb * ct, cb - 1.0) * omega
}

/// Body rate of any smooth attitude function by a central difference
/// (`ω_b = 2 vec(q* q̇)`), for cross-checking closed forms.
pub fn numeric_body_rate(f: impl Fn(f64) -> Quat, t: f64) -> Vec3 {
    let h = 1e-5;
    let dq = (f(t + h).coords - f(t - h).coords) / (2.0 * h);
    vector_part(&mul(&conj(&f(t)), &Quat::from(dq))) * 2.0
}

/// A small deterministic PRNG (SplitMix64) so tests need no seed plumbing.
pub struct SplitMix(pub u64);
impl SplitMix {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [−1, 1).
    pub fn symmetric(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Sample times `t_k` (ns) from 0 for `duration_s` at nominal rate `hz`, each
/// interval scaled by `1 + jitter·u`, `u` uniform in [−1, 1).
pub fn sample_times(hz: f64, duration_s: f64, jitter: f64, seed: u64) -> Vec<u64> {
    let mut rng = SplitMix(seed);
    let h_ns = 1e9 / hz;
    let end = (duration_s * 1e9) as u64;
    let mut t = 0u64;
    let mut out = vec![0u64];
    while t < end {
        let dt = (h_ns * (1.0 + jitter * rng.symmetric())).round() as u64;
        t = (t + dt.max(1)).min(end);
        out.push(t);
    }
    out
}
