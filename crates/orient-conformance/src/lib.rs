//! Test-only: the ingestion conformance cases as data, one table run over
//! every transport (shared memory in `crates/orient-shm/tests/shm/conformance.rs`,
//! HTTP in `crates/orientd/tests/router/conformance_http.rs`; see [`Case`] for how). Each case creates one stream with [`Case::config`],
//! sends its batches in order and expects each batch's outcome; afterwards the
//! stream must be exactly where a reference engine fed only the accepted
//! batches is, with the counters [`Case::expected_counters`] gives.
//!
//! Nothing here depends on a transport. Non-finite numbers cannot be written
//! in JSON: an HTTP runner sends such batches as protobuf
//! ([`Batch::needs_binary`]). Batches with `acc` or `mag` need the v1.1 sample
//! layout on shared memory ([`Batch::has_acc_or_mag`]).

use orient_engine::{EstimatorKind, RawStreamConfig, RejectReason, Sample, UNKNOWN_STREAM};

/// Why a batch is expected to be rejected (the contract's reasons).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reason {
    /// A `t_ns` not after the previous one.
    OutOfOrder,
    /// A NaN or infinite rate component.
    NonFinite,
    /// `|gyro| > max_rate`.
    RateLimit,
    /// More samples than one batch may hold.
    TooLarge,
    /// No stream has the batch's id / `shm_key`.
    UnknownStream,
}

impl Reason {
    /// The HTTP status of the contract for this rejection.
    #[must_use]
    pub fn http_status(self) -> u16 {
        match self {
            Reason::OutOfOrder => 409,
            Reason::NonFinite | Reason::RateLimit => 422,
            Reason::TooLarge => 413,
            Reason::UnknownStream => 404,
        }
    }

    /// The `IngestResult.status` of `proto/shm.md`.
    #[must_use]
    pub fn shm_status(self) -> u32 {
        use orient_wire::shm::*;
        match self {
            Reason::OutOfOrder => STATUS_OUT_OF_ORDER,
            Reason::NonFinite => STATUS_NON_FINITE,
            Reason::RateLimit => STATUS_RATE_LIMIT,
            Reason::TooLarge => STATUS_TOO_LARGE,
            Reason::UnknownStream => STATUS_UNKNOWN_STREAM,
        }
    }

    /// The engine's reason (`None`: an unknown stream, counted by the transport).
    #[must_use]
    pub fn reject_reason(self) -> Option<RejectReason> {
        match self {
            Reason::OutOfOrder => Some(RejectReason::OutOfOrder),
            Reason::NonFinite => Some(RejectReason::NonFinite),
            Reason::RateLimit => Some(RejectReason::RateLimit),
            Reason::TooLarge => Some(RejectReason::TooLarge),
            Reason::UnknownStream => None,
        }
    }

    /// The counter / metric label, the engine's ([`RejectReason::as_str`],
    /// [`UNKNOWN_STREAM`]): written once, there.
    #[must_use]
    pub fn label(self) -> &'static str {
        self.reject_reason()
            .map_or(UNKNOWN_STREAM, RejectReason::as_str)
    }
}

/// A batch's expected outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expect {
    /// Applied whole (HTTP 200, `accepted` = the batch's length).
    Accepted,
    /// Rejected, nothing applied; `index` is the offending sample where one is to blame.
    Rejected {
        /// Why.
        reason: Reason,
        /// The offending sample's index in the batch.
        index: Option<usize>,
    },
}

/// Where a batch goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// The case's stream.
    Stream,
    /// A stream id / `shm_key` that does not exist ([`UNKNOWN_ID`], [`UNKNOWN_KEY`]).
    Unknown,
}

/// The id an HTTP runner posts [`Target::Unknown`] batches to (never created).
pub const UNKNOWN_ID: &str = "conformance-no-such-stream";
/// The `shm_key` a shared-memory runner sends [`Target::Unknown`] batches to.
pub const UNKNOWN_KEY: u64 = 0xdead_beef_0bad_cafe;

/// One batch and what must happen to it.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Where it goes.
    pub target: Target,
    /// Its samples.
    pub samples: Vec<Sample>,
    /// Its outcome.
    pub expect: Expect,
}

impl Batch {
    /// Whether the batch holds a non-finite number (not expressible in JSON).
    #[must_use]
    pub fn needs_binary(&self) -> bool {
        self.samples.iter().any(|s| {
            [Some(s.gyro), s.acc, s.mag]
                .iter()
                .flatten()
                .flatten()
                .any(|x| !x.is_finite())
        })
    }

    /// Whether a sample carries `acc` or `mag` (shared memory: only the
    /// `{prefix}/v1/samples` layout can).
    #[must_use]
    pub fn has_acc_or_mag(&self) -> bool {
        self.samples
            .iter()
            .any(|s| s.acc.is_some() || s.mag.is_some())
    }
}

/// One conformance case.
///
/// Running it over HTTP: `PUT /v1/streams/{name}` with `config`'s fields set
/// (`max_rate`, `max_gap_s`), then for each batch `POST
/// /v1/streams/{name|UNKNOWN_ID}/samples` (protobuf if
/// [`Batch::needs_binary`]) and check the status (`200` or
/// `reason.http_status()`) and, for 200, `accepted`; finally compare
/// `GET /v1/streams/{name}` counters with [`Case::expected_counters`] and
/// `GET .../attitude` with an engine fed the accepted batches.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Its name, also a valid stream id.
    pub name: &'static str,
    /// The stream's configuration.
    pub config: RawStreamConfig,
    /// The batches, in order.
    pub batches: Vec<Batch>,
}

/// Counters a case must leave on its stream.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ExpectedCounters {
    /// Samples accepted.
    pub accepted: u64,
    /// Rejected samples by reason label (only reasons that occur), counted as
    /// the engine does: every sample of a rejected batch, at least 1.
    pub rejected: Vec<(&'static str, u64)>,
    /// Rejected samples sent to an unknown stream (counted globally, not on the stream).
    pub unknown_stream: u64,
}

impl Case {
    /// The counters the case leaves behind.
    #[must_use]
    pub fn expected_counters(&self) -> ExpectedCounters {
        let mut c = ExpectedCounters::default();
        for b in &self.batches {
            match b.expect {
                Expect::Accepted => c.accepted += b.samples.len() as u64,
                Expect::Rejected {
                    reason: Reason::UnknownStream,
                    ..
                } => c.unknown_stream += b.samples.len().max(1) as u64,
                Expect::Rejected { reason, .. } => {
                    let n = b.samples.len().max(1) as u64;
                    match c.rejected.iter_mut().find(|(l, _)| *l == reason.label()) {
                        Some((_, m)) => *m += n,
                        None => c.rejected.push((reason.label(), n)),
                    }
                }
            }
        }
        c
    }

    /// The accepted batches, in order (what a reference engine is fed).
    pub fn accepted_batches(&self) -> impl Iterator<Item = &[Sample]> {
        self.batches
            .iter()
            .filter(|b| b.expect == Expect::Accepted)
            .map(|b| b.samples.as_slice())
    }
}

const MS: u64 = 1_000_000;

fn s(t_ms: u64, gyro: [f64; 3]) -> Sample {
    Sample::gyro(t_ms * MS, gyro)
}

/// `n` samples every 10 ms from `t0_ms` as [`run`], each with an
/// accelerometer reading (near level, a little tilted) and, every `mag_every`
/// samples (0: never), a magnetometer reading (north and down, in µT).
fn sensors(t0_ms: u64, n: usize, mag_every: usize) -> Vec<Sample> {
    run(t0_ms, n)
        .into_iter()
        .enumerate()
        .map(|(k, mut s)| {
            let t = k as f64 * 0.01;
            s.acc = Some([0.3 * t.cos(), -0.2, 9.81 - 0.05 * t]);
            if mag_every > 0 && k % mag_every == 0 {
                s.mag = Some([2.0, 21.0 + t, -43.0]);
            }
            s
        })
        .collect()
}

/// The acc/mag cases (contract v1.1): fused streams accept samples with and
/// without readings; a non-finite reading rejects its batch (422, atomic); a
/// `gyro` stream validates the readings and ignores them.
fn sensor_cases() -> Vec<Case> {
    let with = |kind| RawStreamConfig {
        estimator: Some(kind),
        ..RawStreamConfig::default()
    };
    let w = [0.1, 0.2, 0.3];
    let reading = |t_ms, acc: Option<[f64; 3]>, mag: Option<[f64; 3]>| Sample {
        acc,
        mag,
        ..s(t_ms, w)
    };
    let g = Some([0.0, 0.0, 9.81]);
    let m = Some([0.0, 20.0, -40.0]);
    vec![
        Case {
            name: "imu-acc-some-samples",
            config: with(EstimatorKind::Imu),
            batches: vec![
                ok(sensors(0, 20, 0)),
                ok(run(200, 5)),
                ok(sensors(250, 10, 0)),
            ],
        },
        Case {
            name: "marg-acc-and-mag-at-different-rates",
            config: with(EstimatorKind::Marg),
            batches: vec![
                ok(sensors(0, 30, 4)),
                ok(run(300, 3)),
                ok(sensors(330, 12, 5)),
            ],
        },
        Case {
            name: "non-finite-acc-or-mag",
            config: with(EstimatorKind::Marg),
            batches: vec![
                ok(sensors(0, 5, 1)),
                bad(
                    vec![
                        reading(50, g, m),
                        reading(60, Some([0.0, f64::NAN, 9.8]), m),
                    ],
                    Reason::NonFinite,
                    Some(1),
                ),
                bad(
                    vec![reading(50, g, Some([f64::INFINITY, 0.0, 0.0]))],
                    Reason::NonFinite,
                    Some(0),
                ),
                bad(
                    vec![
                        reading(50, g, None),
                        reading(60, None, m),
                        reading(70, None, Some([0.0, 0.0, f64::NEG_INFINITY])),
                    ],
                    Reason::NonFinite,
                    Some(2),
                ),
                ok(vec![reading(50, g, None), reading(60, None, m)]),
            ],
        },
        Case {
            name: "gyro-stream-validates-acc-mag",
            config: RawStreamConfig::default(),
            batches: vec![
                ok(sensors(0, 10, 2)),
                bad(
                    vec![reading(100, Some([f64::NAN, 0.0, 0.0]), None)],
                    Reason::NonFinite,
                    Some(0),
                ),
                ok(vec![reading(100, g, m)]),
            ],
        },
    ]
}

/// `n` samples every 10 ms from `t0_ms`, at a slowly changing rate.
fn run(t0_ms: u64, n: usize) -> Vec<Sample> {
    (0..n as u64)
        .map(|k| {
            let t = (k as f64) * 0.01;
            s(t0_ms + 10 * k, [0.5 + 0.1 * t, -0.2, 0.3 * (t * 3.0).sin()])
        })
        .collect()
}

fn ok(samples: Vec<Sample>) -> Batch {
    Batch {
        target: Target::Stream,
        samples,
        expect: Expect::Accepted,
    }
}

fn bad(samples: Vec<Sample>, reason: Reason, index: Option<usize>) -> Batch {
    Batch {
        target: Target::Stream,
        samples,
        expect: Expect::Rejected { reason, index },
    }
}

/// Every case.
#[must_use]
pub fn cases() -> Vec<Case> {
    let mut all = gyro_cases();
    all.extend(sensor_cases());
    all
}

/// The v1 cases: gyro samples only.
fn gyro_cases() -> Vec<Case> {
    let dflt = RawStreamConfig::default;
    let w = [0.1, 0.2, 0.3];
    vec![
        Case {
            name: "accepts-in-order",
            config: dflt(),
            batches: vec![ok(run(0, 5)), ok(run(50, 20)), ok(vec![s(1000, w)])],
        },
        Case {
            name: "first-sample-only-sets-clock",
            config: RawStreamConfig {
                initial_attitude: Some([0.0, 0.0, 0.6, 0.8]),
                ..dflt()
            },
            batches: vec![ok(vec![s(5, [1.0, 2.0, 3.0])])],
        },
        Case {
            name: "out-of-order-within-batch",
            config: dflt(),
            batches: vec![
                ok(run(0, 3)),
                bad(
                    vec![s(100, w), s(110, w), s(110, w)],
                    Reason::OutOfOrder,
                    Some(2),
                ),
                bad(vec![s(200, w), s(150, w)], Reason::OutOfOrder, Some(1)),
                ok(vec![s(100, w), s(110, w), s(120, w)]),
            ],
        },
        Case {
            name: "out-of-order-across-batches",
            config: dflt(),
            batches: vec![
                ok(run(0, 4)),
                bad(vec![s(30, w), s(40, w)], Reason::OutOfOrder, Some(0)),
                bad(vec![s(10, w)], Reason::OutOfOrder, Some(0)),
                ok(vec![s(40, w)]),
            ],
        },
        Case {
            name: "non-finite",
            config: dflt(),
            batches: vec![
                ok(run(0, 2)),
                bad(
                    vec![s(20, w), s(30, [f64::NAN, 0.0, 0.0])],
                    Reason::NonFinite,
                    Some(1),
                ),
                bad(
                    vec![s(20, [0.0, f64::INFINITY, 0.0])],
                    Reason::NonFinite,
                    Some(0),
                ),
                bad(
                    vec![s(20, w), s(30, w), s(40, [0.0, 0.0, f64::NEG_INFINITY])],
                    Reason::NonFinite,
                    Some(2),
                ),
                ok(vec![s(20, w), s(30, w)]),
            ],
        },
        Case {
            name: "rate-limit",
            config: RawStreamConfig {
                max_rate: Some(10.0),
                ..dflt()
            },
            batches: vec![
                // |(6, 8, 0)| = 10: at the limit is allowed.
                ok(vec![s(0, [6.0, 8.0, 0.0]), s(10, [0.0, 0.0, -10.0])]),
                bad(
                    vec![s(20, w), s(30, [6.0, 8.0, 0.01])],
                    Reason::RateLimit,
                    Some(1),
                ),
                bad(vec![s(20, [-11.0, 0.0, 0.0])], Reason::RateLimit, Some(0)),
                ok(vec![s(20, w)]),
            ],
        },
        Case {
            name: "too-large",
            config: dflt(),
            batches: vec![
                ok(run(0, 2)),
                bad(run(100, 100_001), Reason::TooLarge, None),
                ok(run(100, 3)),
            ],
        },
        Case {
            name: "unknown-stream",
            config: dflt(),
            batches: vec![
                Batch {
                    target: Target::Unknown,
                    samples: run(0, 3),
                    expect: Expect::Rejected {
                        reason: Reason::UnknownStream,
                        index: None,
                    },
                },
                ok(run(0, 3)),
            ],
        },
        Case {
            name: "gap-is-held",
            config: RawStreamConfig {
                max_gap_s: Some(0.5),
                ..dflt()
            },
            batches: vec![
                ok(run(0, 3)),
                ok(vec![s(2000, [3.0, 0.0, 0.0]), s(2010, [3.0, 0.0, 0.0])]),
            ],
        },
        Case {
            name: "mixed-bad-batch-is-atomic",
            config: RawStreamConfig {
                max_rate: Some(5.0),
                ..dflt()
            },
            batches: vec![
                ok(run(0, 10)),
                // Valid samples first, the bad one last: none may be applied.
                bad(
                    {
                        let mut v = run(100, 50);
                        v.push(s(1000, [0.0, 5.1, 0.0]));
                        v
                    },
                    Reason::RateLimit,
                    Some(50),
                ),
                ok(run(100, 50)),
            ],
        },
    ]
}
