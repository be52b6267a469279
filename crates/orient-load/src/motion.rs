//! Simulated motions: the gyro samples each stream sends and, for the synthetic
//! ones, the attitude they must produce in closed form.
//!
//! The closed-form truth uses its own few lines of quaternion algebra on plain
//! `[x, y, z, w]` arrays (Hamilton product, tf2 convention), deliberately not
//! orient-core's: the closed-form check is there to check the daemon's math, so
//! it must not share it. (The replay check does use orient-core, as a reference
//! integration that checks transport and bookkeeping; see [`crate::verify`].)
//!
//! Every stream starts at `T0_NS` on its own clock. Stream `i` has its own
//! constant "mounting" rotation `A_i` (so streams differ), and its truth is
//! `A_i ⊗ Q(τ)` with `Q` the motion's attitude at motion time `τ`: for body-frame
//! rates, left-multiplying a solution of `q̇ = ½ q ⊗ ω` by a constant is again a
//! solution, so the initial attitude sent to the daemon is `A_i ⊗ Q(τ_0)`.

use std::path::Path;
use std::sync::Arc;

use orient_wire::{Quat, Sample, Vec3};

/// First sample time of every stream, ns (any epoch works; 1 s keeps it readable).
pub const T0_NS: u64 = 1_000_000_000;

/// Half-period of the ramp's triangle wave, s: the rate ramps up for this long,
/// then down, and so on.
pub const RAMP_HALF_PERIOD_S: f64 = 2.0;

/// A simulated motion and its parameters.
#[derive(Debug, Clone)]
pub enum Motion {
    /// Constant body rate of magnitude `omega` (rad/s) about a per-stream axis.
    Constant {
        /// rad/s.
        omega: f64,
    },
    /// Fixed per-stream axis, magnitude a triangle wave between `omega0` and
    /// `omega0 + alpha·RAMP_HALF_PERIOD_S` (slope ±alpha).
    Ramp {
        /// rad/s at τ = 0.
        omega0: f64,
        /// rad/s², the slope of the ramp.
        alpha: f64,
    },
    /// `q(t) = Rz(Ωt)·Rx(β)·Rz(−Ωt)`, body rate `Ω(−sinβ sinΩt, sinβ cosΩt, cosβ − 1)`.
    Coning {
        /// Ω, rad/s.
        omega: f64,
        /// β, rad.
        beta: f64,
    },
    /// A recorded gyro stream, looped as needed; no closed-form truth.
    Replay(Arc<Replay>),
}

/// A recording: strictly increasing times from 0 and body rates in rad/s.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Where it came from.
    pub path: String,
    /// `(t_ns from the first sample, rate rad/s)`.
    pub samples: Vec<Sample>,
    /// Rows dropped because their time did not increase or a value was not finite.
    pub dropped_rows: usize,
    /// The gap inserted between the end of the recording and its next loop, ns
    /// (the recording's mean interval).
    pub loop_gap_ns: u64,
}

/// Why a replay CSV cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CsvError {
    /// The file cannot be opened or its header read.
    #[error("{0}")]
    Read(#[from] csv::Error),
    /// Neither a BROAD nor an x-io header.
    #[error(
        "unknown CSV layout (header {header:?}): expected BROAD columns t_ns,gyr_x,gyr_y,gyr_z \
         or x-io columns \"Time (s)\",\"Gyroscope X (deg/s)\",…"
    )]
    Layout {
        /// The header found.
        header: Vec<String>,
    },
    /// A row cannot be read.
    #[error("row {row}: {source}")]
    Row {
        /// The row's line number (the header is line 1).
        row: usize,
        /// What the reader said.
        source: csv::Error,
    },
    /// A field is not a number.
    #[error("row {row}: {what}{value:?} is not a number")]
    NotANumber {
        /// The row's line number.
        row: usize,
        /// The field's name and a space, or nothing.
        what: &'static str,
        /// The field.
        value: String,
    },
    /// Fewer than two rows could be used.
    #[error("fewer than 2 usable samples")]
    TooFew,
}

/// The two CSV layouts a replay reads, with their columns (time, x, y, z).
enum CsvLayout {
    /// BROAD: `t_ns`, `gyr_x..z` in rad/s.
    Broad([usize; 4]),
    /// x-io: `Time (s)`, `Gyroscope X..Z (deg/s)`.
    Xio([usize; 4]),
}

impl CsvLayout {
    /// Recognises the layout by the header.
    fn detect(headers: &csv::StringRecord) -> Result<Self, CsvError> {
        let col = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
        if let (Some(t), Some(x), Some(y), Some(z)) =
            (col("t_ns"), col("gyr_x"), col("gyr_y"), col("gyr_z"))
        {
            Ok(Self::Broad([t, x, y, z]))
        } else if let (Some(t), Some(x), Some(y), Some(z)) = (
            col("Time (s)"),
            col("Gyroscope X (deg/s)"),
            col("Gyroscope Y (deg/s)"),
            col("Gyroscope Z (deg/s)"),
        ) {
            Ok(Self::Xio([t, x, y, z]))
        } else {
            Err(CsvError::Layout {
                header: headers.iter().map(String::from).collect(),
            })
        }
    }

    /// One row's time (ns) and rate (rad/s); `None` for an x-io row whose
    /// time is not a finite non-negative number (dropped).
    fn read(&self, rec: &csv::StringRecord, row: usize) -> Result<Option<Sample>, CsvError> {
        let num = |i: usize| -> Result<f64, CsvError> {
            let s = rec.get(i).unwrap_or("");
            s.parse::<f64>().map_err(|_| CsvError::NotANumber {
                row,
                what: "",
                value: s.to_string(),
            })
        };
        Ok(Some(match *self {
            Self::Broad([t, x, y, z]) => {
                let t = rec.get(t).unwrap_or("");
                let t = t
                    .parse::<u64>()
                    .or_else(|_| t.parse::<f64>().map(|v| v.round() as u64))
                    .map_err(|_| CsvError::NotANumber {
                        row,
                        what: "t_ns ",
                        value: t.to_string(),
                    })?;
                (t, [num(x)?, num(y)?, num(z)?])
            }
            Self::Xio([t, x, y, z]) => {
                let t = num(t)?;
                if !(t.is_finite() && t >= 0.0) {
                    return Ok(None);
                }
                let d = std::f64::consts::PI / 180.0;
                (
                    (t * 1e9).round() as u64,
                    [num(x)? * d, num(y)? * d, num(z)? * d],
                )
            }
        }))
    }
}

impl Replay {
    /// Loads a BROAD CSV (`t_ns`, `gyr_x..z` in rad/s) or the x-io recording
    /// (`Time (s)`, `Gyroscope X..Z (deg/s)`), recognised by their headers.
    pub fn load(path: &Path) -> Result<Self, CsvError> {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)?;
        let layout = CsvLayout::detect(rdr.headers()?)?;
        let mut samples: Vec<Sample> = Vec::new();
        let mut dropped_rows = 0;
        let mut t_first: Option<u64> = None;
        for (line, rec) in rdr.records().enumerate() {
            let row = line + 2;
            let rec = rec.map_err(|source| CsvError::Row { row, source })?;
            let Some((t_ns, rate)) = layout.read(&rec, row)? else {
                dropped_rows += 1;
                continue;
            };
            let t0 = *t_first.get_or_insert(t_ns);
            let Some(rel) = t_ns.checked_sub(t0) else {
                dropped_rows += 1;
                continue;
            };
            let increasing = samples.last().is_none_or(|&(prev, _)| rel > prev);
            if !increasing || !rate.iter().all(|v| v.is_finite()) {
                dropped_rows += 1;
                continue;
            }
            samples.push((rel, rate));
        }
        if samples.len() < 2 {
            return Err(CsvError::TooFew);
        }
        let span = samples.last().map_or(0, |s| s.0);
        let loop_gap_ns = (span / (samples.len() as u64 - 1)).max(1);
        Ok(Self {
            path: path.display().to_string(),
            samples,
            dropped_rows,
            loop_gap_ns,
        })
    }

    /// The recording's mean sample rate, Hz.
    pub fn mean_rate_hz(&self) -> f64 {
        1e9 / self.loop_gap_ns as f64
    }

    /// Time of looped sample `j` (sample `j mod n` of loop `j div n`), ns from the
    /// start of loop 0.
    fn looped_t_ns(&self, j: u64) -> u64 {
        let n = self.samples.len() as u64;
        let span = self.samples[self.samples.len() - 1].0 + self.loop_gap_ns;
        (j / n) * span + self.samples[(j % n) as usize].0
    }
}

impl Motion {
    /// Short name, as on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Motion::Constant { .. } => "constant",
            Motion::Ramp { .. } => "ramp",
            Motion::Coning { .. } => "coning",
            Motion::Replay(_) => "replay",
        }
    }

    /// The largest body-rate magnitude the motion produces, rad/s (`None` for a
    /// replay: it is whatever was recorded).
    pub fn max_rate(&self) -> Option<f64> {
        match *self {
            Motion::Constant { omega } => Some(omega.abs()),
            Motion::Ramp { omega0, alpha } => Some(
                omega0
                    .abs()
                    .max((omega0 + alpha * RAMP_HALF_PERIOD_S).abs()),
            ),
            Motion::Coning { omega, beta } => Some((2.0 * omega * (beta / 2.0).sin()).abs()),
            Motion::Replay(_) => None,
        }
    }
}

/// One stream's sample generator and closed-form truth.
#[derive(Debug, Clone)]
pub struct StreamMotion {
    motion: Motion,
    /// The constant mounting rotation `A_i`.
    mount: Quat,
    /// Fixed rotation axis for constant and ramp motions.
    axis: Vec3,
    /// Motion time at T0_NS, s (a per-stream phase).
    phase_s: f64,
    /// Nominal period of synthetic samples, ns.
    period_ns: f64,
    /// Jitter as a fraction of the period.
    jitter: f64,
    /// Seed of this stream's jitter sequence.
    seed: u64,
    /// Replay: index of the stream's first sample in the looped recording.
    offset: u64,
}

impl StreamMotion {
    /// The motion of stream `index` of `count`.
    pub fn new(
        motion: &Motion,
        index: usize,
        count: usize,
        rate_hz: f64,
        jitter: f64,
        seed: u64,
    ) -> Self {
        let i = index as f64;
        let mount = from_rotation_vector(scale3(normalize3([1.0, 2.0, 3.0]), 0.37 * i));
        let axis = normalize3([(0.7 * i + 0.1).sin(), (1.3 * i).cos(), 0.5]);
        let offset = match motion {
            Motion::Replay(r) => (r.samples.len() * index / count.max(1)) as u64,
            _ => 0,
        };
        Self {
            motion: motion.clone(),
            mount,
            axis,
            phase_s: 0.0137 * i,
            period_ns: 1e9 / rate_hz,
            jitter,
            seed: seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            offset,
        }
    }

    /// Sample `k` of this stream (k = 0, 1, 2, …): strictly increasing times.
    pub fn sample(&self, k: u64) -> Sample {
        let t_ns = match &self.motion {
            Motion::Replay(r) => {
                T0_NS + r.looped_t_ns(k + self.offset) - r.looped_t_ns(self.offset)
            }
            _ => {
                let j = if k == 0 || self.jitter == 0.0 {
                    0.0
                } else {
                    self.jitter * unit_noise(self.seed, k)
                };
                T0_NS + ((k as f64 + j) * self.period_ns).round() as u64
            }
        };
        (t_ns, self.rate(t_ns, k))
    }

    fn tau(&self, t_ns: u64) -> f64 {
        (t_ns - T0_NS) as f64 * 1e-9 + self.phase_s
    }

    fn rate(&self, t_ns: u64, k: u64) -> Vec3 {
        let tau = self.tau(t_ns);
        match &self.motion {
            Motion::Constant { omega } => scale3(self.axis, *omega),
            Motion::Ramp { omega0, alpha } => scale3(self.axis, ramp_rate(*omega0, *alpha, tau)),
            Motion::Coning { omega, beta } => {
                let (sb, cb) = beta.sin_cos();
                let (s, c) = (omega * tau).sin_cos();
                [-omega * sb * s, omega * sb * c, omega * (cb - 1.0)]
            }
            Motion::Replay(r) => {
                let n = r.samples.len() as u64;
                r.samples[((k + self.offset) % n) as usize].1
            }
        }
    }

    /// The attitude to configure on the daemon: the truth at the first sample.
    pub fn initial_attitude(&self) -> Quat {
        self.truth(T0_NS).unwrap_or(self.mount)
    }

    /// The closed-form attitude at `t_ns` (`None` for a replay).
    pub fn truth(&self, t_ns: u64) -> Option<Quat> {
        let tau = self.tau(t_ns);
        let q = match &self.motion {
            Motion::Constant { omega } => from_rotation_vector(scale3(self.axis, omega * tau)),
            Motion::Ramp { omega0, alpha } => {
                from_rotation_vector(scale3(self.axis, ramp_angle(*omega0, *alpha, tau)))
            }
            Motion::Coning { omega, beta } => {
                let rz = |a: f64| from_rotation_vector([0.0, 0.0, a]);
                let rx = from_rotation_vector([*beta, 0.0, 0.0]);
                qmul(qmul(rz(omega * tau), rx), rz(-omega * tau))
            }
            Motion::Replay(_) => return None,
        };
        Some(qmul(self.mount, q))
    }

    /// The ramp's slope sign (+1 or −1) at `t_ns` (0 for other motions).
    pub fn ramp_slope_sign(&self, t_ns: u64) -> f64 {
        match self.motion {
            Motion::Ramp { .. } => {
                let m = (self.tau(t_ns) / RAMP_HALF_PERIOD_S).floor() as i64;
                if m.rem_euclid(2) == 0 { 1.0 } else { -1.0 }
            }
            _ => 0.0,
        }
    }

    /// Whether the ramp's slope changes sign between `a_ns` and `b_ns`.
    pub fn kink_between(&self, a_ns: u64, b_ns: u64) -> bool {
        match self.motion {
            Motion::Ramp { .. } => {
                let seg = |t: u64| (self.tau(t) / RAMP_HALF_PERIOD_S).floor();
                seg(a_ns) != seg(b_ns)
            }
            _ => false,
        }
    }
}

fn ramp_rate(omega0: f64, alpha: f64, tau: f64) -> f64 {
    let p = RAMP_HALF_PERIOD_S;
    let m = (tau / p).floor();
    let s = tau - m * p;
    if (m as i64).rem_euclid(2) == 0 {
        omega0 + alpha * s
    } else {
        omega0 + alpha * p - alpha * s
    }
}

/// `∫₀^τ ramp_rate`, in closed form segment by segment.
fn ramp_angle(omega0: f64, alpha: f64, tau: f64) -> f64 {
    let p = RAMP_HALF_PERIOD_S;
    let m = (tau / p).floor();
    let s = tau - m * p;
    let full = omega0 * p + 0.5 * alpha * p * p;
    let part = if (m as i64).rem_euclid(2) == 0 {
        omega0 * s + 0.5 * alpha * s * s
    } else {
        (omega0 + alpha * p) * s - 0.5 * alpha * s * s
    };
    m * full + part
}

/// Deterministic uniform noise in [-1, 1] for (seed, k): splitmix64.
fn unit_noise(seed: u64, k: u64) -> f64 {
    let mut z = seed.wrapping_add(k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

// --- plain-array quaternion algebra, independent of orient-core -------------

/// Hamilton product `a ⊗ b` of `[x, y, z, w]` quaternions (eq. 1.3).
pub fn qmul(a: Quat, b: Quat) -> Quat {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// Conjugate.
pub fn qconj([x, y, z, w]: Quat) -> Quat {
    [-x, -y, -z, w]
}

/// The unit quaternion of rotation vector `phi` (axis × angle, rad).
pub fn from_rotation_vector(phi: Vec3) -> Quat {
    let a = (phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]).sqrt();
    let (s, c) = (0.5 * a).sin_cos();
    // sin(a/2)/a, with its Taylor series near 0.
    let k = if a < 1e-8 { 0.5 - a * a / 48.0 } else { s / a };
    [k * phi[0], k * phi[1], k * phi[2], c]
}

/// Rotation angle between two unit quaternions as rotations, rad in [0, π]
/// (`2 atan2(|vec(a* ⊗ b)|, |w|)`, accurate near 0, sign-insensitive).
pub fn angle_between(a: Quat, b: Quat) -> f64 {
    let d = qmul(qconj(a), b);
    let v = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    2.0 * v.atan2(d[3].abs())
}

fn scale3(v: Vec3, s: f64) -> Vec3 {
    [v[0] * s, v[1] * s, v[2] * s]
}

fn normalize3(v: Vec3) -> Vec3 {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    scale3(v, 1.0 / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The body rate of each synthetic motion is `2 q* ⊗ q̇` of its closed-form
    /// attitude (central difference), so samples and truth agree.
    #[test]
    fn rates_are_the_derivative_of_the_truth() {
        let motions = [
            Motion::Constant { omega: 1.3 },
            Motion::Ramp {
                omega0: 2.0,
                alpha: 0.7,
            },
            Motion::Coning {
                omega: std::f64::consts::TAU,
                beta: 10f64.to_radians(),
            },
        ];
        for m in &motions {
            let s = StreamMotion::new(m, 3, 8, 100.0, 0.0, 1);
            for t_ns in [
                T0_NS + 123_456_789,
                T0_NS + 2_500_000_000,
                T0_NS + 7_000_000_000,
            ] {
                let h = 1000u64;
                let (q0, q1, q) = (
                    s.truth(t_ns - h).unwrap(),
                    s.truth(t_ns + h).unwrap(),
                    s.truth(t_ns).unwrap(),
                );
                let dt = 2.0 * h as f64 * 1e-9;
                let qdot: Quat = std::array::from_fn(|i| (q1[i] - q0[i]) / dt);
                let w = qmul(qconj(q), qdot);
                let rate = s.rate(t_ns, 0);
                for i in 0..3 {
                    assert!(
                        (2.0 * w[i] - rate[i]).abs() < 1e-5,
                        "{}: {:?} vs {rate:?}",
                        m.name(),
                        w
                    );
                }
            }
        }
    }

    #[test]
    fn jittered_times_increase_and_stay_near_nominal() {
        let s = StreamMotion::new(&Motion::Constant { omega: 1.0 }, 0, 1, 100.0, 0.5, 7);
        let mut prev = 0;
        for k in 0..10_000 {
            let (t, _) = s.sample(k);
            assert!(t > prev || k == 0);
            assert!((t as f64 - (T0_NS as f64 + k as f64 * 1e7)).abs() <= 0.5 * 1e7 + 1.0);
            prev = t;
        }
        assert_eq!(s.sample(0).0, T0_NS);
    }

    #[test]
    fn ramp_angle_is_continuous_across_kinks() {
        for tau in [2.0, 4.0, 6.0] {
            let a = ramp_angle(1.0, 0.5, tau - 1e-9);
            let b = ramp_angle(1.0, 0.5, tau + 1e-9);
            assert!((a - b).abs() < 1e-7, "{tau}: {a} {b}");
        }
    }

    #[test]
    fn looped_replay_times_keep_increasing() {
        let r = Replay {
            path: "x".into(),
            samples: vec![(0, [0.0; 3]), (10, [0.0; 3]), (25, [0.0; 3])],
            dropped_rows: 0,
            loop_gap_ns: 12,
        };
        let s = StreamMotion::new(&Motion::Replay(Arc::new(r)), 1, 2, 100.0, 0.0, 1);
        let ts: Vec<u64> = (0..7).map(|k| s.sample(k).0 - T0_NS).collect();
        // offset 1: samples 1, 2, then loop 1 (span 37): 0, 1, 2, then loop 2.
        assert_eq!(ts, vec![0, 15, 27, 37, 52, 64, 74]);
    }
}
