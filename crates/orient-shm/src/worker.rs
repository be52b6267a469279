//! The shared-memory thread: opens the services of `proto/shm.md`, waits in an
//! iceoryx2 WaitSet, applies gyro batches to the engine, publishes results and
//! attitudes, and cleans up after dead nodes. Also [`prepare`] and the handles.

use crate::config::Settings;
use crate::error::ShmError;
use crate::sink::{Event, Outbox, Pending, Shared, ShmSink};
use crate::stats::{ShmHooks, ShmStats, add, slot};
use crate::{ShmConfig, stats};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use orient_core::quat::to_xyzw;
use orient_core::rotation::to_matrix;
use orient_engine::{AttitudeView, Engine, IngestError, Sample};
use orient_wire::shm::{
    ATTITUDE_HAS_T, Attitude, GyroBatchHeader, GyroSample, IngestResult, NO_INDEX, STATUS_ACCEPTED,
    STATUS_MALFORMED, STATUS_NON_FINITE, STATUS_OUT_OF_ORDER, STATUS_RATE_LIMIT, STATUS_TOO_LARGE,
    STATUS_UNKNOWN_STREAM, ServiceNames,
};
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The thread's ports use the single-threaded ipc flavour (faster; they never
/// leave the thread). The sink's wake notifier is ipc_threadsafe; both
/// interoperate on the same services.
type S = ipc::Service;

/// Gyro batches handled before the outbox is flushed again, so a flood of
/// input cannot starve attitude publishing.
const BATCHES_PER_PASS: usize = 256;

/// Per-stream attitude services are opened on a thread of their own (an open
/// is file-system work: about a millisecond on an idle machine, tens under
/// load), so thousands of new streams never stall ingest; their ports are
/// `ipc_threadsafe` so that they can be handed over.
type TS = ipc_threadsafe::Service;

/// How long the start waits for the existing streams' attitude services (the
/// rest open in the background, their updates kept for them).
const STARTUP_OPEN_BUDGET: Duration = Duration::from_secs(2);

/// Longest wait before retrying a stream whose attitude service failed to open
/// (the wait doubles from `cleanup_interval` on each failure).
const MAX_RETRY: Duration = Duration::from_secs(60);

/// Open files one stream's attitude services cost the daemon: 7 without
/// listeners (measured with iceoryx2 0.10: 6.8 per stream at 621 streams —
/// the services' dynamic segments and port tags, the data segment), plus one
/// socket per connected listener; budgeted for two listeners per stream.
pub const FILES_PER_STREAM_SERVICE: u64 = 9;

/// The most streams that get an attitude service of their own: `configured`,
/// lowered so that their files fit in `open_files_limit` with a quarter of it
/// (at least 256) left for everything else (HTTP connections, the store).
#[must_use]
pub fn attitude_service_limit(configured: usize, open_files_limit: u64) -> usize {
    let reserve = (open_files_limit / 4).max(256);
    let fit = open_files_limit.saturating_sub(reserve) / FILES_PER_STREAM_SERVICE;
    configured.min(usize::try_from(fit).unwrap_or(usize::MAX))
}

fn service_name(name: &str) -> Result<ServiceName, ShmError> {
    ServiceName::new(name).map_err(|e| ShmError::iox(format!("use service name {name:?}"), e))
}

fn node_builder(settings: &Settings, name: &str) -> Result<NodeBuilder, ShmError> {
    let node_name =
        NodeName::new(name).map_err(|e| ShmError::iox(format!("use node name {name:?}"), e))?;
    // Signal handling off: the daemon's own SIGINT/SIGTERM handling stays in
    // charge; iceoryx2 must not install handlers or swallow signals.
    Ok(NodeBuilder::new()
        .name(&node_name)
        .config(&settings.iox)
        .signal_handling_mode(SignalHandlingMode::Disabled))
}

/// Validates `config` and creates the engine sink and the handle that starts
/// the thread once the engine exists.
///
/// Creates the daemon's private wake event service; fails if another live
/// daemon already uses this prefix (and iceoryx2 root/prefix).
pub fn prepare(config: ShmConfig) -> Result<(Arc<dyn orient_engine::Sink>, PendingShm), ShmError> {
    // iceoryx2 logs in its own format to stderr; every failure it reports is
    // also returned to us as an error, which we log in ours. Errors only,
    // unless IOX2_LOG_LEVEL asks for more (for debugging iceoryx2 itself).
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let settings = config.validate()?;
    let names = ServiceNames::new(&settings.raw.prefix);
    let node = node_builder(&settings, "orientd-sink")?
        .create::<ipc_threadsafe::Service>()
        .map_err(|e| ShmError::iox("create the sink's iceoryx2 node", e))?;
    node.try_cleanup_dead_nodes();
    let wake_service = node
        .service_builder(&service_name(&names.wake())?)
        .event()
        .max_notifiers(1)
        .max_listeners(1)
        .open_or_create()
        .map_err(|e| ShmError::iox(format!("open service {}", names.wake()), e))?;
    let wake = wake_service.notifier_builder().create().map_err(|e| {
        ShmError::iox(
            format!(
                "create the wake notifier on {} (is another daemon using this prefix?)",
                names.wake()
            ),
            e,
        )
    })?;
    let shared = Arc::new(Shared {
        outbox: parking_lot::Mutex::new(Outbox::default()),
        capacity: settings.raw.outbox_capacity,
        wake_armed: std::sync::atomic::AtomicBool::new(false),
        wake,
        stop: std::sync::atomic::AtomicBool::new(false),
        counters: Arc::new(stats::Counters::default()),
    });
    let sink = Arc::new(ShmSink {
        shared: shared.clone(),
    });
    Ok((
        sink,
        PendingShm {
            settings,
            shared,
            _sink_node: node,
        },
    ))
}

/// The adapter between [`prepare`] and [`PendingShm::start`].
pub struct PendingShm {
    settings: Settings,
    shared: Arc<Shared>,
    /// Keeps the wake service alive (the notifier lives in the sink).
    _sink_node: Node<ipc_threadsafe::Service>,
}

impl std::fmt::Debug for PendingShm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PendingShm")
            .field("prefix", &self.settings.raw.prefix)
            .finish_non_exhaustive()
    }
}

impl PendingShm {
    /// Starts the shared-memory thread on `engine` (which must have been built
    /// with this adapter's sink). Returns once every service is open, or with
    /// the first error. `hooks` is told about every batch.
    pub fn start(
        self,
        engine: Arc<Engine>,
        hooks: Arc<dyn ShmHooks>,
    ) -> Result<ShmHandle, ShmError> {
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        let shared = self.shared.clone();
        let settings = self.settings.clone();
        let thread = std::thread::Builder::new()
            .name("orientd-shm".into())
            .spawn(move || {
                crate::sink::ON_SHM_THREAD.with(|c| c.set(Arc::as_ptr(&shared) as usize));
                let (mut w, listeners) = match Worker::open(settings, engine, hooks, shared) {
                    Ok(w) => {
                        let _ = tx.send(Ok(()));
                        w
                    }
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        return;
                    }
                };
                if let Err(e) = w.run(&listeners) {
                    tracing::error!(error = %e, "shared-memory thread stopped");
                }
            })
            .map_err(|e| ShmError::Thread(e.to_string()))?;
        match rx.recv() {
            Ok(Ok(())) => Ok(ShmHandle {
                shared: self.shared,
                thread: Some(thread),
                _sink_node: Some(self._sink_node),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.join();
                Err(ShmError::Thread("died while opening the services".into()))
            }
        }
    }
}

/// Reads the adapter's totals ([`ShmHandle::stats_reader`]); cheap to clone.
#[derive(Clone)]
pub struct StatsReader(Arc<stats::Counters>);

impl StatsReader {
    /// Totals since start (after shutdown: the final ones).
    #[must_use]
    pub fn stats(&self) -> ShmStats {
        self.0.snapshot()
    }
}

impl std::fmt::Debug for StatsReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("StatsReader").finish_non_exhaustive()
    }
}

/// The running adapter. [`ShmHandle::shutdown`] (or drop) stops and joins the thread.
pub struct ShmHandle {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    _sink_node: Option<Node<ipc_threadsafe::Service>>,
}

impl std::fmt::Debug for ShmHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShmHandle")
            .field("running", &self.thread.is_some())
            .finish_non_exhaustive()
    }
}

impl ShmHandle {
    /// Totals since start.
    #[must_use]
    pub fn stats(&self) -> ShmStats {
        self.shared.counters.snapshot()
    }

    /// A handle on the totals alone (for a metrics exporter that reads them
    /// at scrape time); it keeps no iceoryx2 resource alive.
    #[must_use]
    pub fn stats_reader(&self) -> StatsReader {
        StatsReader(self.shared.counters.clone())
    }

    /// Stops the thread (its services close when it exits) and waits for it.
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        if let Some(t) = self.thread.take() {
            self.shared.stop.store(true, Ordering::Release);
            // Force a notification: the armed flag may be set already.
            let _ = self.shared.wake.notify();
            if t.join().is_err() {
                tracing::error!("shared-memory thread panicked");
            }
        }
    }
}

impl Drop for ShmHandle {
    fn drop(&mut self) {
        self.stop();
    }
}

/// One stream's attitude ports.
struct StreamPorts {
    factory: PubSubFactory<TS, Attitude, ()>,
    publisher: Publisher<TS, Attitude, ()>,
    notifier: Notifier<TS>,
    /// Fingerprint of the subscriber set at the last tick (a change means a
    /// newcomer to hand the history to and wake, or a leaver).
    subscribers_seen: u128,
}

/// Work for the [`Opener`] thread.
enum Job {
    /// Open this stream's attitude services.
    Open(u64),
    /// Close these (a deleted stream's): removing a service is file-system
    /// work too.
    Close(Box<StreamPorts>),
}

/// The thread that opens (and closes) per-stream attitude services: takes
/// [`Job`]s, answers each open with the ports (or the error) and wakes the
/// worker. Stops when the worker drops its request sender, or at shutdown.
struct Opener {
    requests: std::sync::mpsc::Sender<Job>,
    replies: std::sync::mpsc::Receiver<Opened>,
    /// Set when the worker goes: queued jobs are then skipped.
    stop: Arc<std::sync::atomic::AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// The opener's answer to `Job::Open(key)`.
struct Opened {
    key: u64,
    ports: Result<StreamPorts, ShmError>,
}

impl Opener {
    fn start(settings: &Settings, shared: Arc<Shared>) -> Result<Self, ShmError> {
        let node = node_builder(settings, "orientd-opener")?
            .create::<TS>()
            .map_err(|e| ShmError::iox("create the opener's iceoryx2 node", e))?;
        let (requests, rx) = std::sync::mpsc::channel::<Job>();
        let (tx, replies) = std::sync::mpsc::channel();
        let names = ServiceNames::new(&settings.raw.prefix);
        let settings = settings.clone();
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stopped = stop.clone();
        let thread = std::thread::Builder::new()
            .name("orientd-shm-open".into())
            .spawn(move || {
                while let Ok(job) = rx.recv() {
                    if stopped.load(Ordering::Acquire) || shared.stop.load(Ordering::Acquire) {
                        break;
                    }
                    let key = match job {
                        Job::Open(key) => key,
                        Job::Close(ports) => {
                            drop(ports);
                            continue;
                        }
                    };
                    let ports = open_stream(&node, &names, &settings, key).or_else(|_| {
                        // Typically a crashed daemon's publisher that is still
                        // registered: clean up dead nodes and try once more.
                        node.try_cleanup_dead_nodes();
                        open_stream(&node, &names, &settings, key)
                    });
                    if tx.send(Opened { key, ports }).is_err() {
                        break;
                    }
                    let _ = shared.wake.notify();
                }
            })
            .map_err(|e| ShmError::Thread(e.to_string()))?;
        Ok(Self {
            requests,
            replies,
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for Opener {
    fn drop(&mut self) {
        // The thread ends after its current job: queued ones are skipped.
        self.stop.store(true, Ordering::Release);
        let (dead, _) = std::sync::mpsc::channel();
        self.requests = dead;
        if let Some(t) = self.thread.take()
            && t.join().is_err()
        {
            tracing::error!("the attitude-service opener thread panicked");
        }
    }
}

/// The thread's listeners, kept apart from [`Worker`] because the WaitSet
/// borrows them while the worker is borrowed mutably.
struct Listeners {
    gyro: Listener<S>,
    wake: Listener<S>,
}

/// A stream whose attitude service is being opened: the updates since (the
/// last `attitude_buffer` of them, replayed in order when the service opens,
/// so that a subscriber that outlived a daemon restart misses nothing a
/// subscriber buffer would have kept). `cancelled`: the stream was deleted
/// meanwhile (its service is closed when the open returns; one open per
/// stream is ever in flight, so a re-created stream waits for it).
struct Requested {
    updates: std::collections::VecDeque<Pending>,
    cancelled: bool,
    /// The wait before retrying should this open fail (doubles per failure).
    wait: Duration,
}

/// A stream whose attitude service failed to open: its updates since it was
/// requested (bounded like [`Requested::updates`]) and when to try again.
struct Retry {
    updates: std::collections::VecDeque<Pending>,
    at: Instant,
    /// The wait after the next failure.
    next_wait: Duration,
}

struct Worker {
    settings: Settings,
    engine: Arc<Engine>,
    hooks: Arc<dyn ShmHooks>,
    shared: Arc<Shared>,
    node: Node<S>,
    gyro: Subscriber<S, [GyroSample], GyroBatchHeader>,
    results: Publisher<S, IngestResult, ()>,
    results_notifier: Notifier<S>,
    /// `{prefix}/v1/attitudes`: every update of every stream.
    all: Publisher<S, Attitude, ()>,
    all_notifier: Notifier<S>,
    /// Something was published on `all` since its last notification.
    all_dirty: bool,
    streams: HashMap<u64, StreamPorts>,
    /// The most entries `streams` may have (see [`attitude_service_limit`]).
    service_limit: usize,
    /// Streams whose attitude service the opener thread is opening, with
    /// their latest update.
    requested: HashMap<u64, Requested>,
    /// The change number of each stream's last published update.
    last_version: HashMap<u64, u64>,
    opener: Opener,
    /// Streams whose attitude service could not be opened.
    failed: HashMap<u64, Retry>,
    samples: Vec<Sample>,
    outbox: Outbox,
    last_cleanup: Instant,
}

impl Worker {
    fn open(
        settings: Settings,
        engine: Arc<Engine>,
        hooks: Arc<dyn ShmHooks>,
        shared: Arc<Shared>,
    ) -> Result<(Self, Listeners), ShmError> {
        let c = &settings.raw;
        let names = ServiceNames::new(&c.prefix);
        let node = node_builder(&settings, "orientd")?
            .create::<S>()
            .map_err(|e| ShmError::iox("create the daemon's iceoryx2 node", e))?;
        // Crashed daemons and clients of an earlier run must not block us.
        node.try_cleanup_dead_nodes();
        let max_nodes = c.max_clients + 4;

        let gyro_name = service_name(&names.gyro())?;
        let gyro = node
            .service_builder(&gyro_name)
            .publish_subscribe::<[GyroSample]>()
            .user_header::<GyroBatchHeader>()
            .enable_safe_overflow(false)
            .history_size(0)
            .subscriber_max_buffer_size(c.ingest_buffer)
            .subscriber_max_borrowed_samples(2)
            .max_publishers(c.max_clients)
            .max_subscribers(1)
            .max_nodes(max_nodes)
            .open_or_create()
            .map_err(|e| ShmError::iox(format!("open service {}", names.gyro()), e))?
            .subscriber_builder()
            .buffer_size(c.ingest_buffer)
            .create()
            .map_err(|e| {
                ShmError::iox(
                    format!(
                        "subscribe to {} (is another daemon using this prefix?)",
                        names.gyro()
                    ),
                    e,
                )
            })?;
        let gyro_listener = node
            .service_builder(&gyro_name)
            .event()
            .max_notifiers(c.max_clients)
            .max_listeners(1)
            .max_nodes(max_nodes)
            .open_or_create()
            .map_err(|e| ShmError::iox(format!("open event service {}", names.gyro()), e))?
            .listener_builder()
            .create()
            .map_err(|e| ShmError::iox(format!("listen on {}", names.gyro()), e))?;
        let wake_listener = node
            .service_builder(&service_name(&names.wake())?)
            .event()
            .max_notifiers(1)
            .max_listeners(1)
            .open_or_create()
            .map_err(|e| ShmError::iox(format!("open service {}", names.wake()), e))?
            .listener_builder()
            .create()
            .map_err(|e| ShmError::iox(format!("listen on {}", names.wake()), e))?;
        let results = node
            .service_builder(&service_name(&names.results())?)
            .publish_subscribe::<IngestResult>()
            .enable_safe_overflow(true)
            .history_size(0)
            .subscriber_max_buffer_size(c.results_buffer)
            .max_publishers(1)
            .max_subscribers(c.max_subscribers)
            .max_nodes(c.max_subscribers + 4)
            .open_or_create()
            .map_err(|e| ShmError::iox(format!("open service {}", names.results()), e))?
            .publisher_builder()
            .create()
            .map_err(|e| ShmError::iox(format!("publish on {}", names.results()), e))?;
        let results_notifier = notifier_on(&node, &names.results(), c.max_subscribers)?;
        let all_name = names.attitudes();
        let all = attitude_service(&node, &all_name, 0, c.attitudes_buffer, c.max_subscribers)?
            .publisher_builder()
            .create()
            .map_err(|e| ShmError::iox(format!("publish on {all_name}"), e))?;
        let all_notifier = notifier_on(&node, &all_name, c.max_subscribers)?;
        let open_files = open_files_limit();
        let service_limit = attitude_service_limit(c.max_attitude_services, open_files);
        shared
            .counters
            .attitude_services_limit
            .store(service_limit as u64, Ordering::Relaxed);
        if service_limit < c.max_attitude_services
            && c.max_attitude_services == ShmConfig::default().max_attitude_services
        {
            // The default, sized to the open-file limit the process raised
            // itself to: a fact to know, not a fault.
            tracing::info!(
                open_files,
                limit = service_limit,
                "per-stream attitude services sized to the open-file limit; \
                 further streams are published on {all_name} only (raise LimitNOFILE / ulimit -n for more)"
            );
        } else if service_limit < c.max_attitude_services {
            tracing::warn!(
                open_files,
                limit = service_limit,
                configured = c.max_attitude_services,
                "the open-file limit allows fewer per-stream attitude services than configured; \
                 further streams are published on {all_name} only (raise LimitNOFILE / ulimit -n)"
            );
        }
        let opener = Opener::start(&settings, shared.clone())?;
        let mut w = Self {
            engine,
            hooks,
            shared,
            node,
            gyro,
            results,
            results_notifier,
            all,
            all_notifier,
            all_dirty: false,
            streams: HashMap::new(),
            service_limit,
            requested: HashMap::new(),
            last_version: HashMap::new(),
            opener,
            failed: HashMap::new(),
            samples: Vec::new(),
            outbox: Outbox::default(),
            last_cleanup: Instant::now(),
            settings,
        };
        // Streams that exist already (restored from disk) get their latest
        // attitude published, so subscribers that survived a restart, and late
        // joiners, see it.
        for view in w.engine.list() {
            if let Ok(a) = w.engine.attitude(&view.id) {
                w.publish(&pending_of(view.shm_key, &a));
            }
        }
        w.notify_all();
        w.await_opened(STARTUP_OPEN_BUDGET);
        Ok((
            w,
            Listeners {
                gyro: gyro_listener,
                wake: wake_listener,
            },
        ))
    }

    fn run(&mut self, l: &Listeners) -> Result<(), ShmError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| ShmError::iox("create the WaitSet", e))?;
        let g_gyro = waitset
            .attach_notification(&l.gyro)
            .map_err(|e| ShmError::iox("attach the gyro listener", e))?;
        let g_wake = waitset
            .attach_notification(&l.wake)
            .map_err(|e| ShmError::iox("attach the wake listener", e))?;
        let g_tick = waitset
            .attach_interval(self.settings.raw.tick)
            .map_err(|e| ShmError::iox("attach the tick", e))?;
        while !self.shared.stop.load(Ordering::Acquire) {
            let mut tick = false;
            let r = waitset.wait_and_process_once(|id| {
                if id.has_event_from(&g_gyro) {
                    let _ = l.gyro.try_wait(|_| {});
                }
                if id.has_event_from(&g_wake) {
                    let _ = l.wake.try_wait(|_| {});
                }
                if id.has_event_from(&g_tick) {
                    tick = true;
                }
                CallbackProgression::Continue
            });
            if let Err(e) = r {
                tracing::warn!(error = ?e, "WaitSet wait failed");
                std::thread::sleep(self.settings.raw.tick);
            }
            if self.shared.stop.load(Ordering::Acquire) {
                break;
            }
            // Gyro batches are drained on every wake, not only on a gyro event:
            // a client that forgets to notify is still served within one tick.
            loop {
                let n = self.drain_gyro();
                self.flush();
                if n > 0 {
                    let _ = self.results_notifier.notify();
                }
                if n < BATCHES_PER_PASS {
                    break;
                }
            }
            self.install_opened();
            if tick {
                self.on_tick();
            }
        }
        // Publish what the last batches produced before the services close.
        self.flush();
        Ok(())
    }

    /// Handles up to [`BATCHES_PER_PASS`] gyro batches; returns how many.
    fn drain_gyro(&mut self) -> usize {
        let mut n = 0;
        while n < BATCHES_PER_PASS {
            let sample = match self.gyro.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    add(&self.shared.counters.receive_errors, 1);
                    tracing::warn!(error = ?e, "receiving a gyro batch failed");
                    break;
                }
            };
            n += 1;
            let header = *sample.user_header();
            self.samples.clear();
            self.samples.extend(
                sample
                    .payload()
                    .iter()
                    .map(|g| Sample::gyro(g.t_ns, g.gyro)),
            );
            // Release the shared-memory sample before the engine works on the copy.
            drop(sample);
            let result = self.ingest(header);
            match self.results.send_copy(result) {
                Ok(_) => add(&self.shared.counters.results_published, 1),
                Err(e) => tracing::debug!(error = ?e, "publishing an ingest result failed"),
            }
        }
        n
    }

    fn ingest(&mut self, h: GyroBatchHeader) -> IngestResult {
        let len = self.samples.len() as u64;
        let mut r = IngestResult {
            shm_key: h.shm_key,
            batch_seq: h.batch_seq,
            accepted: 0,
            t_ns: 0,
            status: STATUS_ACCEPTED,
            index: NO_INDEX,
        };
        let c = &self.shared.counters;
        match self.engine.ingest_by_key(h.shm_key, &self.samples) {
            Ok(ok) => {
                add(&c.batches_accepted, 1);
                add(&c.samples_accepted, len);
                self.hooks.accepted(len);
                r.accepted = len;
                r.t_ns = ok.t_ns.unwrap_or(0);
            }
            Err(e) => {
                let (status, index) = classify(&e);
                r.status = status;
                r.index = index.map_or(NO_INDEX, |i| u32::try_from(i).unwrap_or(NO_INDEX));
                // As the engine counts: every sample of the batch, at least 1.
                let n = len.max(1);
                let label = c.reject(slot(e.reason()), n);
                self.hooks.rejected(label, n);
            }
        }
        r
    }

    /// Publishes everything in the outbox, in order.
    fn flush(&mut self) {
        let mut out = std::mem::take(&mut self.outbox);
        self.shared.take(&mut out);
        for ev in out.queue.drain(..) {
            self.apply(ev);
        }
        for (_, ev) in out.overflow.drain() {
            self.apply(ev);
        }
        self.outbox = out;
        self.notify_all();
    }

    /// One wake-up for the subscribers of `{prefix}/v1/attitudes` per flush.
    fn notify_all(&mut self) {
        if std::mem::take(&mut self.all_dirty) {
            let _ = self.all_notifier.notify();
        }
    }

    fn apply(&mut self, ev: Event) {
        match ev {
            Event::Update(p) => {
                // Updates of one stream from two threads may arrive in the
                // other order: never publish one older than the last.
                let last = self.last_version.entry(p.shm_key).or_insert(0);
                if p.change < *last {
                    add(&self.shared.counters.attitudes_coalesced, 1);
                    return;
                }
                *last = p.change;
                self.publish(&p);
            }
            Event::Removed(key) => {
                self.last_version.remove(&key);
                if let Some(ports) = self.streams.remove(&key) {
                    self.shared
                        .counters
                        .attitude_services
                        .fetch_sub(1, Ordering::Relaxed);
                    // Closed off the ingest path (dropped here if the opener is gone).
                    let _ = self.opener.requests.send(Job::Close(Box::new(ports)));
                }
                self.failed.remove(&key);
                // An open still on its way is closed when it returns.
                if let Some(r) = self.requested.get_mut(&key) {
                    r.cancelled = true;
                    r.updates.clear();
                }
            }
        }
    }

    /// Publishes an update on `{prefix}/v1/attitudes` and on the stream's own
    /// service, or queues that service to be opened.
    fn publish(&mut self, p: &Pending) {
        let c = &self.shared.counters;
        let msg = attitude_message(p);
        match self.all.send_copy(msg) {
            Ok(_) => {
                add(&c.attitudes_multiplexed, 1);
                self.all_dirty = true;
            }
            Err(e) => {
                add(&c.attitude_errors, 1);
                tracing::debug!(error = ?e, "publishing on the attitudes service failed");
            }
        }
        if let Some(ports) = self.streams.get_mut(&p.shm_key) {
            send_attitude(ports, &msg, c);
        } else if let Some(r) = self.failed.get_mut(&p.shm_key) {
            keep(&mut r.updates, *p, self.settings.raw.attitude_buffer);
        } else if let Some(r) = self.requested.get_mut(&p.shm_key) {
            // (Re-created while its old open is in flight: the open serves it.)
            r.cancelled = false;
            keep(&mut r.updates, *p, self.settings.raw.attitude_buffer);
        } else if self.streams.len() + self.requested.len() + self.failed.len()
            >= self.service_limit
        {
            add(&c.attitude_refused, 1);
        } else if self.engine.id_for_key(p.shm_key).is_some() {
            // (Not for an update that raced with its stream's deletion: the
            // engine notifies outside the stream's lock.)
            let first_wait = self.settings.raw.cleanup_interval.min(MAX_RETRY);
            self.request(
                p.shm_key,
                std::collections::VecDeque::from([*p]),
                first_wait,
            );
        }
    }

    /// Asks the opener thread for the stream's attitude service.
    fn request(&mut self, key: u64, updates: std::collections::VecDeque<Pending>, wait: Duration) {
        if self.opener.requests.send(Job::Open(key)).is_ok() {
            self.requested.insert(
                key,
                Requested {
                    updates,
                    cancelled: false,
                    wait,
                },
            );
        } else {
            add(&self.shared.counters.attitude_errors, 1);
        }
    }

    /// Waits up to `budget` for the requested services (at start, so that
    /// subscribers that outlived a restart see the restored attitudes at once).
    fn await_opened(&mut self, budget: Duration) {
        let deadline = Instant::now() + budget;
        while !self.requested.is_empty() {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.opener.replies.recv_timeout(left) {
                Ok(o) => self.install(o),
                Err(_) => break,
            }
        }
    }

    /// Takes the services the opener thread has opened.
    fn install_opened(&mut self) {
        while let Ok(o) = self.opener.replies.try_recv() {
            self.install(o);
        }
    }

    /// One opened service gets its stream's updates since the request (its
    /// history ends on the latest); a failure waits for a retry. The service
    /// of a stream deleted meanwhile is closed on the opener thread.
    fn install(&mut self, o: Opened) {
        let Some(r) = self.requested.remove(&o.key) else {
            return;
        };
        if r.cancelled {
            if let Ok(ports) = o.ports {
                let _ = self.opener.requests.send(Job::Close(Box::new(ports)));
            }
            return;
        }
        let key = o.key;
        let c = &self.shared.counters;
        match o.ports {
            Ok(mut ports) => {
                add(&c.attitude_services, 1);
                for p in &r.updates {
                    send_attitude(&mut ports, &attitude_message(p), c);
                }
                self.streams.insert(key, ports);
            }
            Err(e) => {
                add(&c.attitude_errors, 1);
                let wait = r.wait;
                tracing::warn!(error = %e, shm_key = key, retry_in = ?wait, "no attitude service");
                self.failed.insert(
                    key,
                    Retry {
                        updates: r.updates,
                        at: Instant::now() + wait,
                        next_wait: (wait * 2).min(MAX_RETRY),
                    },
                );
            }
        }
    }

    /// Streams whose retry time has come go back to the open queue (their
    /// next failure waits twice as long, up to [`MAX_RETRY`]).
    fn retry_failed(&mut self) {
        let now = Instant::now();
        let due: Vec<u64> = self
            .failed
            .iter()
            .filter(|(_, r)| r.at <= now)
            .map(|(k, _)| *k)
            .collect();
        // A failed stream keeps its place under the limit, so retrying it
        // never pushes the count over.
        for key in due {
            if let Some(r) = self.failed.remove(&key) {
                self.request(key, r.updates, r.next_wait);
            }
        }
    }

    fn on_tick(&mut self) {
        // Late joiners: a publisher hands its history (the latest attitude) to
        // a new subscriber only when it updates its connections, so do that
        // when the subscriber count moved, and wake the newcomer.
        for ports in self.streams.values_mut() {
            let now = subscriber_fingerprint(&ports.factory);
            if now != ports.subscribers_seen {
                let _ = ports.publisher.update_connections();
                // A wake for everyone; the newcomer finds the history, the
                // others find nothing new.
                let _ = ports.notifier.notify();
                ports.subscribers_seen = now;
            }
        }
        let _ = self.results.update_connections();
        let _ = self.all.update_connections();
        self.retry_failed();
        if self.last_cleanup.elapsed() >= self.settings.raw.cleanup_interval {
            self.last_cleanup = Instant::now();
            let state = self.node.try_cleanup_dead_nodes();
            if state.cleanups > 0 {
                add(&self.shared.counters.dead_nodes_cleaned, state.cleanups);
                tracing::info!(cleaned = state.cleanups, "removed dead iceoryx2 nodes");
            }
        }
    }
}

/// Appends `p` to a stream's kept updates, dropping the oldest beyond `cap`.
fn keep(updates: &mut std::collections::VecDeque<Pending>, p: Pending, cap: usize) {
    if updates.len() >= cap {
        updates.pop_front();
    }
    updates.push_back(p);
}

/// Sends one attitude on a stream's own service and wakes its listeners.
fn send_attitude(ports: &mut StreamPorts, msg: &Attitude, c: &stats::Counters) {
    match ports.publisher.send_copy(*msg) {
        Ok(_) => add(&c.attitudes_published, 1),
        Err(e) => {
            add(&c.attitude_errors, 1);
            tracing::debug!(error = ?e, shm_key = msg.shm_key, "publishing an attitude failed");
        }
    }
    let _ = ports.notifier.notify();
}

/// A notifier on the event service `name` (created with room for `listeners`).
fn notifier_on<T: iceoryx2::service::Service>(
    node: &Node<T>,
    name: &str,
    listeners: usize,
) -> Result<Notifier<T>, ShmError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(1)
        .max_listeners(listeners)
        .max_nodes(listeners + 4)
        .open_or_create()
        .map_err(|e| ShmError::iox(format!("open event service {name}"), e))?
        .notifier_builder()
        .create()
        .map_err(|e| ShmError::iox(format!("notify on {name}"), e))
}

/// The process's soft limit of open files (what the kernel enforces).
fn open_files_limit() -> u64 {
    rlimit::getrlimit(rlimit::Resource::NOFILE).map_or(1024, |(soft, _)| soft)
}

/// An attitude publish-subscribe service the daemon publishes on (one
/// publisher, safe overflow on: a slow subscriber never holds it up).
fn attitude_service<T: iceoryx2::service::Service>(
    node: &Node<T>,
    name: &str,
    history: usize,
    buffer: usize,
    subscribers: usize,
) -> Result<PubSubFactory<T, Attitude, ()>, ShmError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<Attitude>()
        .enable_safe_overflow(true)
        .history_size(history)
        .subscriber_max_buffer_size(buffer)
        .max_publishers(1)
        .max_subscribers(subscribers)
        .max_nodes(subscribers + 4)
        .open_or_create()
        .map_err(|e| ShmError::iox(format!("open service {name}"), e))
}

fn open_stream(
    node: &Node<TS>,
    names: &ServiceNames,
    settings: &Settings,
    shm_key: u64,
) -> Result<StreamPorts, ShmError> {
    let c = &settings.raw;
    let name_s = names.attitude(shm_key);
    let factory = attitude_service(node, &name_s, 1, c.attitude_buffer, c.max_subscribers)?;
    let publisher = factory
        .publisher_builder()
        .create()
        .map_err(|e| ShmError::iox(format!("publish on {name_s}"), e))?;
    let notifier = notifier_on(node, &name_s, c.max_subscribers)?;
    let subscribers_seen = subscriber_fingerprint(&factory);
    Ok(StreamPorts {
        factory,
        publisher,
        notifier,
        subscribers_seen,
    })
}

/// Identifies the current set of subscribers (sum of their unique ids and
/// their count): changes whenever one joins or leaves, even both between ticks.
fn subscriber_fingerprint(f: &PubSubFactory<TS, Attitude, ()>) -> u128 {
    let mut sum = 0u128;
    let mut n = 0u128;
    f.dynamic_config().list_subscribers(|d| {
        sum = sum.wrapping_add(d.subscriber_id.value());
        n += 1;
        CallbackProgression::Continue
    });
    sum.wrapping_add(n << 100)
}

/// The status code and offending index of a rejection.
fn classify(e: &IngestError) -> (u32, Option<usize>) {
    match e {
        IngestError::NotFound(_) => (STATUS_UNKNOWN_STREAM, None),
        IngestError::OutOfOrder { index, .. } => (STATUS_OUT_OF_ORDER, Some(*index)),
        IngestError::NonFinite { index, .. } => (STATUS_NON_FINITE, Some(*index)),
        IngestError::RateLimit { index, .. } => (STATUS_RATE_LIMIT, Some(*index)),
        IngestError::TooLarge { .. } => (STATUS_TOO_LARGE, None),
        // A reason added to the engine later: reported, never mistaken for success.
        _ => (STATUS_MALFORMED, None),
    }
}

pub(crate) fn pending_of(shm_key: u64, view: &AttitudeView) -> Pending {
    Pending {
        shm_key,
        change: 0,
        view: *view,
    }
}

/// The wire message of an update: the same numbers HTTP's attitude and forces
/// documents carry (the engine's view and its forces; body-frame forces).
pub(crate) fn attitude_message(p: &Pending) -> Attitude {
    let a = &p.view;
    let m = to_matrix(&a.attitude);
    let f = a.forces().body;
    Attitude {
        shm_key: p.shm_key,
        t_ns: a.t_ns.unwrap_or(0),
        samples: a.samples,
        flags: if a.t_ns.is_some() { ATTITUDE_HAS_T } else { 0 },
        reserved: 0,
        quaternion: to_xyzw(&a.attitude),
        matrix: [
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 0)],
            m[(1, 1)],
            m[(1, 2)],
            m[(2, 0)],
            m[(2, 1)],
            m[(2, 2)],
        ],
        angular_velocity: a.body_rate.into(),
        angular_acceleration: a.body_angular_acceleration.into(),
        centrifugal: f.centrifugal.into(),
        coriolis: f.coriolis.into(),
        euler: f.euler.into(),
        total: f.total.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::attitude_service_limit;

    #[test]
    fn the_service_limit_leaves_room_for_other_files() {
        // systemd unit (LimitNOFILE=65536): the configured 4096 fits.
        assert_eq!(attitude_service_limit(4096, 65_536), 4096);
        // This VM (20,000): a quarter kept back, 9 files per stream.
        assert_eq!(attitude_service_limit(4096, 20_000), 1666);
        // A default shell (1,024): 256 kept back.
        assert_eq!(attitude_service_limit(4096, 1024), 85);
        // Tiny or absurd limits never underflow or overflow.
        assert_eq!(attitude_service_limit(4096, 100), 0);
        assert_eq!(attitude_service_limit(7, u64::MAX), 7);
    }
}
