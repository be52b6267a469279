//! The shared-memory sample transport (`--transport shm`, proto/shm.md): gyro
//! batches are published on `{prefix}/v1/gyro`, outcomes read from
//! `{prefix}/v1/gyro/results`, and freshness measured by a subscriber of the
//! all-streams attitude service `{prefix}/v1/attitudes`.
//!
//! iceoryx2 `ipc` ports are `!Send`, so they live on their own threads:
//! [`ShmClient`] owns one thread that publishes and collects results; the
//! async senders hand it batches through a channel and get each outcome back
//! on a oneshot. [`freshness`] runs on a blocking thread of its own.
//!
//! Waking without polling: after each pass in which it handled gyro batches,
//! the daemon notifies the event service of the results service's name (after
//! publishing the pass's results and attitudes). The client thread sleeps on a
//! listener of that event; waits have a timeout (wake-ups are hints: results
//! are drained after every wake-up, timeout or not).
//!
//! Freshness uses one subscription for the whole fleet, not one per watched
//! stream: the per-stream attitude services exist only for a limited number of
//! streams and each costs file descriptors in every process that opens it.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use orient_wire::Sample;
use orient_wire::json::IngestResponse;
use orient_wire::shm::{
    Attitude, GyroBatchHeader, GyroSample, IngestResult, STATUS_ACCEPTED, STATUS_MALFORMED,
    STATUS_NON_FINITE, STATUS_OUT_OF_ORDER, STATUS_RATE_LIMIT, STATUS_TOO_LARGE,
    STATUS_UNKNOWN_STREAM, ServiceNames,
};

use crate::transport::BatchOutcome;

/// Where the daemon's services are (its `--shm-prefix`, and the iceoryx2
/// root path and file prefix, when not iceoryx2's defaults).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShmSettings {
    /// Service-name prefix (`orientd` by default).
    pub prefix: String,
    /// iceoryx2 `global.root-path` (default: iceoryx2's, `/tmp/iceoryx2/`).
    pub iox_root: Option<PathBuf>,
    /// iceoryx2 `global.prefix` (default: iceoryx2's, `iox2_`).
    pub iox_prefix: Option<String>,
}

/// How long to wait for the daemon's services to appear.
const OPEN_TIMEOUT: Duration = Duration::from_secs(10);
/// Fallback wait when no wake-up comes (wake-ups are hints).
const WAIT: Duration = Duration::from_millis(100);
/// Retry delay for an undelivered batch (`send() = 0`), as proto/shm.md suggests.
const RETRY: Duration = Duration::from_millis(10);

/// Why the shared-memory transport could not be set up or used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ShmError {
    /// An iceoryx2 setting (`--iox-root`, `--iox-prefix`) or a name built
    /// from `--shm-prefix` that iceoryx2 does not accept.
    #[error("{what} {value:?}: {detail}")]
    Name {
        /// The flag or name.
        what: &'static str,
        /// The value given.
        value: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A service of the daemon did not appear within the open timeout.
    #[error(
        "opening {service}: {detail} (is the daemon's shm on, with this --shm-prefix and iceoryx2 root/prefix?)"
    )]
    Open {
        /// The service.
        service: String,
        /// iceoryx2's last answer.
        detail: String,
    },
    /// An iceoryx2 call failed (creating the node or a port, loaning, sending).
    #[error("{what}: {detail}")]
    Port {
        /// What was attempted.
        what: &'static str,
        /// iceoryx2's reason.
        detail: String,
    },
    /// The client thread could not be spawned, or died opening its ports.
    #[error("the shm client thread: {0}")]
    Thread(String),
}

/// An iceoryx2 failure of `what`.
fn port(what: &'static str, e: impl std::fmt::Debug) -> ShmError {
    ShmError::Port {
        what,
        detail: format!("{e:?}"),
    }
}

/// `value`, refused by iceoryx2 as `what`.
fn refused(what: &'static str, value: &str, e: impl std::fmt::Debug) -> ShmError {
    ShmError::Name {
        what,
        value: value.to_string(),
        detail: format!("{e:?}"),
    }
}

type Res<T> = Result<T, ShmError>;

fn iox_config(s: &ShmSettings) -> Res<iceoryx2::config::Config> {
    let mut c = iceoryx2::config::Config::default();
    if let Some(root) = &s.iox_root {
        let mut r = root.display().to_string();
        if !r.ends_with('/') {
            r.push('/');
        }
        c.global.set_root_path(
            &iceoryx2::prelude::Path::new(r.as_bytes())
                .map_err(|e| refused("--iox-root", &r, e))?,
        );
    }
    if let Some(p) = &s.iox_prefix {
        c.global.prefix = FileName::new(p.as_bytes()).map_err(|e| refused("--iox-prefix", p, e))?;
    }
    Ok(c)
}

fn node(s: &ShmSettings, name: &str) -> Res<Node<ipc::Service>> {
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| refused("node name", name, e))?)
        .config(&iox_config(s)?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| port("creating an iceoryx2 node", e))
}

fn service_name(n: &str) -> Res<ServiceName> {
    ServiceName::new(n).map_err(|e| refused("service name", n, e))
}

/// Retries `f` (services appear asynchronously) until `deadline`.
fn eventually<T, E: std::fmt::Debug>(
    what: &str,
    deadline: Instant,
    mut f: impl FnMut() -> Result<T, E>,
) -> Res<T> {
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) if Instant::now() >= deadline => {
                return Err(ShmError::Open {
                    service: what.to_string(),
                    detail: format!("{e:?}"),
                });
            }
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
}

/// The HTTP status a result's `status` corresponds to (proto/shm.md).
pub fn http_status(status: u32) -> u16 {
    match status {
        STATUS_ACCEPTED => 200,
        STATUS_OUT_OF_ORDER => 409,
        STATUS_NON_FINITE | STATUS_RATE_LIMIT => 422,
        STATUS_TOO_LARGE => 413,
        STATUS_MALFORMED => 400,
        STATUS_UNKNOWN_STREAM => 404,
        _ => 500,
    }
}

fn outcome(r: &IngestResult) -> BatchOutcome {
    if r.status == STATUS_ACCEPTED {
        BatchOutcome::Accepted(IngestResponse {
            accepted: r.accepted,
            t_ns: (r.t_ns != 0).then_some(r.t_ns),
            // Not carried by the result; the harness does not check it.
            attitude: [0.0, 0.0, 0.0, 1.0],
        })
    } else {
        BatchOutcome::Rejected {
            status: http_status(r.status),
            detail: format!("shm status {} (sample index {})", r.status, r.index),
        }
    }
}

struct Cmd {
    shm_key: u64,
    samples: Vec<GyroSample>,
    reply: tokio::sync::oneshot::Sender<BatchOutcome>,
}

/// The shared-memory client: one thread with the publisher, the results
/// subscriber and the results listener. Cheap to share (`Arc`).
pub struct ShmClient {
    tx: std::sync::Mutex<Option<mpsc::Sender<Cmd>>>,
    keys: HashMap<String, u64>,
    thread: std::sync::Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl std::fmt::Debug for ShmClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShmClient")
            .field("streams", &self.keys.len())
            .finish()
    }
}

impl ShmClient {
    /// Starts the client thread and waits until its ports are open.
    /// `keys`: stream id → `shm_key`.
    pub fn start(
        settings: &ShmSettings,
        keys: HashMap<String, u64>,
        max_batch: usize,
        timeout: Duration,
    ) -> Res<Self> {
        let (tx, rx) = mpsc::channel();
        let (ready_tx, ready_rx) = mpsc::channel();
        let s = settings.clone();
        let thread = std::thread::Builder::new()
            .name("orient-load-shm".into())
            .spawn(move || match Ports::open(&s, max_batch) {
                Ok(p) => {
                    let _ = ready_tx.send(Ok(()));
                    p.run(&rx, timeout);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            })
            .map_err(|e| ShmError::Thread(format!("spawning it: {e}")))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                tx: std::sync::Mutex::new(Some(tx)),
                keys,
                thread: std::sync::Mutex::new(Some(thread)),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => Err(ShmError::Thread("it died while opening its ports".into())),
        }
    }

    /// Publishes one batch for stream `id` and waits for its result.
    pub async fn send_batch(&self, id: &str, batch: &[Sample]) -> BatchOutcome {
        let Some(&shm_key) = self.keys.get(id) else {
            return BatchOutcome::Unknown {
                error: format!("shm: no shm_key for stream {id:?}"),
            };
        };
        let (reply, rx) = tokio::sync::oneshot::channel();
        let cmd = Cmd {
            shm_key,
            samples: batch
                .iter()
                .map(|&(t_ns, gyro)| GyroSample { t_ns, gyro })
                .collect(),
            reply,
        };
        let sent = match self.tx.lock() {
            Ok(g) => g.as_ref().is_some_and(|tx| tx.send(cmd).is_ok()),
            Err(_) => false,
        };
        if !sent {
            return BatchOutcome::Unknown {
                error: "shm: the client thread has stopped".into(),
            };
        }
        rx.await.unwrap_or_else(|_| BatchOutcome::Unknown {
            error: "shm: the client thread dropped the batch".into(),
        })
    }

    /// Stops the thread (after the batches it holds are answered or timed out).
    pub fn shutdown(&self) {
        if let Ok(mut g) = self.tx.lock() {
            g.take();
        }
        if let Some(t) = self.thread.lock().ok().and_then(|mut g| g.take()) {
            let _ = t.join();
        }
    }
}

impl Drop for ShmClient {
    fn drop(&mut self) {
        self.shutdown();
    }
}

struct Ports {
    _node: Node<ipc::Service>,
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, [GyroSample], GyroBatchHeader>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    results: iceoryx2::port::subscriber::Subscriber<ipc::Service, IngestResult, ()>,
    /// Notified by the daemon after each pass that handled gyro batches.
    results_listener: iceoryx2::port::listener::Listener<ipc::Service>,
}

struct InFlight {
    shm_key: u64,
    reply: tokio::sync::oneshot::Sender<BatchOutcome>,
    deadline: Instant,
}

impl Ports {
    fn open(s: &ShmSettings, max_batch: usize) -> Res<Self> {
        let node = node(s, "orient-load")?;
        let names = ServiceNames::new(&s.prefix);
        let gyro = service_name(&names.gyro())?;
        let deadline = Instant::now() + OPEN_TIMEOUT;
        let service = eventually(&names.gyro(), deadline, || {
            node.service_builder(&gyro)
                .publish_subscribe::<[GyroSample]>()
                .user_header::<GyroBatchHeader>()
                .open()
        })?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_batch.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| port("gyro publisher", e))?;
        let notifier = eventually("the gyro event service", deadline, || {
            node.service_builder(&gyro).event().open()
        })?
        .notifier_builder()
        .create()
        .map_err(|e| port("gyro notifier", e))?;
        let results_name = service_name(&names.results())?;
        // The daemon notifies this after publishing a pass's results.
        let results_listener = eventually("the results event service", deadline, || {
            node.service_builder(&results_name).event().open()
        })?
        .listener_builder()
        .create()
        .map_err(|e| port("results listener", e))?;
        let results = eventually(&names.results(), deadline, || {
            node.service_builder(&results_name)
                .publish_subscribe::<IngestResult>()
                .open()
        })?
        .subscriber_builder()
        .create()
        .map_err(|e| port("results subscriber", e))?;
        Ok(Self {
            _node: node,
            publisher,
            notifier,
            results,
            results_listener,
        })
    }

    /// Serves commands until the channel closes.
    fn run(self, rx: &mpsc::Receiver<Cmd>, timeout: Duration) {
        let mut queue: Vec<Cmd> = Vec::new();
        let mut inflight: HashMap<u64, InFlight> = HashMap::new();
        let mut seq: u64 = 0;
        let mut open = true;
        loop {
            if !open && queue.is_empty() && inflight.is_empty() {
                break;
            }
            if open && queue.is_empty() && inflight.is_empty() {
                match rx.recv() {
                    Ok(c) => queue.push(c),
                    Err(_) => {
                        open = false;
                        continue;
                    }
                }
            }
            while open {
                match rx.try_recv() {
                    Ok(c) => queue.push(c),
                    Err(mpsc::TryRecvError::Empty) => break,
                    Err(mpsc::TryRecvError::Disconnected) => open = false,
                }
            }
            let published = self.publish(&mut queue, &mut inflight, &mut seq, timeout);
            if published > 0 {
                let _ = self.notifier.notify();
            }
            // Sleep on the results event (or retry soon if the daemon's
            // buffer was full), then drain the results.
            if !inflight.is_empty() || !queue.is_empty() {
                let wait = if queue.is_empty() { WAIT } else { RETRY };
                if self.results_listener.timed_wait(|_| {}, wait).is_err() {
                    std::thread::sleep(RETRY);
                }
            }
            self.collect_results(&mut inflight);
            expire(&mut inflight);
        }
    }

    /// Publishes what is queued, one batch per publish, and returns how many
    /// went out; what the daemon could not take stays queued.
    fn publish(
        &self,
        queue: &mut Vec<Cmd>,
        inflight: &mut HashMap<u64, InFlight>,
        seq: &mut u64,
        timeout: Duration,
    ) -> usize {
        // Publish what is queued, one batch per publish; keep what the
        // daemon could not take (send() = 0) for the next round.
        let mut published = 0;
        let mut undelivered = Vec::new();
        for c in queue.drain(..) {
            *seq += 1;
            match send(&self.publisher, c.shm_key, *seq, &c.samples) {
                Ok(true) => {
                    published += 1;
                    inflight.insert(
                        *seq,
                        InFlight {
                            shm_key: c.shm_key,
                            reply: c.reply,
                            deadline: Instant::now() + timeout,
                        },
                    );
                }
                Ok(false) => undelivered.push(c),
                Err(e) => {
                    let _ = c.reply.send(BatchOutcome::Unknown {
                        error: format!("shm: publishing: {e}"),
                    });
                }
            }
        }
        *queue = undelivered;
        published
    }

    /// Answers the in-flight batches whose results have arrived.
    fn collect_results(&self, inflight: &mut HashMap<u64, InFlight>) {
        loop {
            match self.results.receive() {
                Ok(Some(r)) => {
                    if let Some(f) = inflight.get(&r.batch_seq)
                        && f.shm_key == r.shm_key
                        && let Some(f) = inflight.remove(&r.batch_seq)
                    {
                        let _ = f.reply.send(outcome(&r));
                    }
                }
                Ok(None) => break,
                Err(_) => break,
            }
        }
    }
}

/// Expires the in-flight batches past their deadline.
fn expire(inflight: &mut HashMap<u64, InFlight>) {
    let now = Instant::now();
    let expired: Vec<u64> = inflight
        .iter()
        .filter(|(_, f)| now >= f.deadline)
        .map(|(s, _)| *s)
        .collect();
    for s in expired {
        if let Some(f) = inflight.remove(&s) {
            let _ = f.reply.send(BatchOutcome::Unknown {
                error: "timeout: no shm result for the batch".into(),
            });
        }
    }
}

/// Publishes one batch; `Ok(false)`: not delivered (daemon busy or absent).
fn send(
    publisher: &iceoryx2::port::publisher::Publisher<ipc::Service, [GyroSample], GyroBatchHeader>,
    shm_key: u64,
    batch_seq: u64,
    samples: &[GyroSample],
) -> Res<bool> {
    let mut s = publisher
        .loan_slice_uninit(samples.len())
        .map_err(|e| port("loan", e))?;
    *s.user_header_mut() = GyroBatchHeader { shm_key, batch_seq };
    let s = s.write_from_fn(|i| samples[i]);
    let n = s.send().map_err(|e| port("send", e))?;
    Ok(n > 0)
}

/// One watched stream: its index in the fleet and `shm_key`.
#[derive(Debug, Clone, Copy)]
pub struct Watched {
    /// Fleet index.
    pub index: usize,
    /// The stream's `shm_key`.
    pub shm_key: u64,
}

/// The subscriber's buffer on `{prefix}/v1/attitudes` (capped by the
/// service's maximum): every update of every stream goes through it.
const ATTITUDES_BUFFER: usize = 1024;

/// Freshness over shared memory, on the calling (blocking) thread: subscribes
/// once to the all-streams attitude service `{prefix}/v1/attitudes` (listener
/// first, then subscriber, as proto/shm.md says), sleeps on its listener and,
/// for every attitude received of a `watched` stream (matched by `shm_key`;
/// other streams' are ignored), calls `seen(index, samples, now)`. Runs until
/// `stop()` (checked after every wake-up or timeout). `ready` is called once
/// subscribed. Returns the number of errors (failed waits and receives).
pub fn freshness(
    settings: &ShmSettings,
    watched: &[Watched],
    ready: impl FnOnce(),
    stop: impl Fn() -> bool,
    mut seen: impl FnMut(usize, u64, Instant),
) -> Res<u64> {
    let node = node(settings, "orient-load-fresh")?;
    let names = ServiceNames::new(&settings.prefix);
    let all = names.attitudes();
    let name = service_name(&all)?;
    let deadline = Instant::now() + OPEN_TIMEOUT;
    let index: HashMap<u64, usize> = watched.iter().map(|w| (w.shm_key, w.index)).collect();
    let listener = eventually(&format!("the {all} event service"), deadline, || {
        node.service_builder(&name).event().open()
    })?
    .listener_builder()
    .create()
    .map_err(|e| port("attitudes listener", e))?;
    let service = eventually(&all, deadline, || {
        node.service_builder(&name)
            .publish_subscribe::<Attitude>()
            .open()
    })?;
    let buffer = ATTITUDES_BUFFER.min(service.static_config().subscriber_max_buffer_size());
    let sub = service
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| port("attitudes subscriber", e))?;
    ready();
    let mut errors = 0;
    // A full buffer's worth received: more may be waiting, receive again
    // (with a fresh `now`) before sleeping.
    let mut more = false;
    while !stop() {
        if !more && listener.timed_wait(|_| {}, WAIT).is_err() {
            errors += 1;
            std::thread::sleep(RETRY);
        }
        more = false;
        let now = Instant::now();
        let mut n = 0;
        loop {
            match sub.receive() {
                Ok(Some(a)) => {
                    if let Some(&i) = index.get(&a.shm_key) {
                        seen(i, a.samples, now);
                    }
                    n += 1;
                    if n >= buffer {
                        more = true;
                        break;
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    errors += 1;
                    break;
                }
            }
        }
    }
    Ok(errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn result_statuses_map_to_the_http_statuses_they_stand_for() {
        for (status, http, reason) in [
            (STATUS_OUT_OF_ORDER, 409, "out_of_order"),
            (STATUS_NON_FINITE, 422, "unprocessable"),
            (STATUS_RATE_LIMIT, 422, "unprocessable"),
            (STATUS_TOO_LARGE, 413, "too_large"),
            (STATUS_MALFORMED, 400, "malformed"),
            (STATUS_UNKNOWN_STREAM, 404, "unknown_stream"),
        ] {
            let r = IngestResult {
                shm_key: 7,
                batch_seq: 3,
                accepted: 0,
                t_ns: 0,
                status,
                index: 1,
            };
            match outcome(&r) {
                BatchOutcome::Rejected { status: s, .. } => {
                    assert_eq!(s, http, "status {status}");
                    assert_eq!(crate::transport::reason(s), reason);
                }
                other => panic!("status {status}: {other:?}"),
            }
        }
        let ok = IngestResult {
            shm_key: 7,
            batch_seq: 4,
            accepted: 10,
            t_ns: 99,
            status: STATUS_ACCEPTED,
            index: orient_wire::shm::NO_INDEX,
        };
        match outcome(&ok) {
            BatchOutcome::Accepted(r) => {
                assert_eq!((r.accepted, r.t_ns), (10, Some(99)));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(http_status(99), 500);
    }

    #[test]
    fn settings_iceoryx2_refuses_are_typed_errors_that_name_the_flag() {
        let settings = |root: Option<&str>, prefix: Option<&str>| ShmSettings {
            prefix: "orientd".into(),
            iox_root: root.map(PathBuf::from),
            iox_prefix: prefix.map(str::to_string),
        };
        let e = iox_config(&settings(None, Some("a/b"))).unwrap_err();
        assert!(
            matches!(&e, ShmError::Name { what: "--iox-prefix", value, .. } if value == "a/b"),
            "{e:?}"
        );
        assert!(e.to_string().starts_with("--iox-prefix \"a/b\": "), "{e}");
        assert!(iox_config(&settings(Some("/tmp/x"), Some("iox2_"))).is_ok());
        let e = crate::error::LoadError::from(e);
        assert_eq!(e.exit_code(), 7, "{e}");
        assert!(
            e.to_string().starts_with("shared memory: --iox-prefix"),
            "{e}"
        );
    }
}
