//! Ingestion conformance cases as data: one table, run over every transport
//! (shared memory in `tests/conformance.rs` here; HTTP in orientd, see
//! [`Case`] for how). Each case creates one stream with [`Case::config`],
//! sends its batches in order and expects each batch's outcome; afterwards the
//! stream must be exactly where a reference engine fed only the accepted
//! batches is, with the counters [`Case::expected_counters`] gives.
//!
//! Nothing here depends on a transport. Non-finite rates cannot be written in
//! JSON: an HTTP runner sends such batches as protobuf ([`Batch::needs_binary`]).

use orient_engine::{RawStreamConfig, Sample};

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

    /// The counter / metric label (`RejectReason::as_str`, or `unknown_stream`).
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Reason::OutOfOrder => "out_of_order",
            Reason::NonFinite => "non_finite",
            Reason::RateLimit => "rate_limit",
            Reason::TooLarge => "too_large",
            Reason::UnknownStream => crate::UNKNOWN_STREAM,
        }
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
        self.samples
            .iter()
            .any(|s| !s.gyro.iter().all(|x| x.is_finite()))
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
