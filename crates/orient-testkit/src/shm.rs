//! The shared-memory fixtures of orient-shm's tests and bench and of the
//! system tests (feature `shm`), one definition of each: a test's private
//! iceoryx2 world ([`ShmWorld`]: its own root path, file prefix and orientd
//! service prefix, so parallel tests never meet), an in-process daemon
//! (engine + adapter, [`Daemon`]) and Rust clients written from
//! `proto/shm.md` alone.

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use orient_engine::{Engine, EngineConfig, RawStreamConfig, Sample, StreamId};
use orient_shm::{ShmConfig, ShmHandle, ShmHooks};
use orient_wire::shm::{
    Attitude, EstimatedAttitude, GyroBatchHeader, GyroSample, IngestResult, SAMPLE_HAS_ACC,
    SAMPLE_HAS_MAG, SensorSample, ServiceNames,
};
use std::fmt::Debug;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Generous: only bounds how long a broken test hangs (never asserted as speed).
pub const TIMEOUT: Duration = Duration::from_secs(20);

/// One test's private iceoryx2 world. Declare it first in a test, so that it
/// is dropped last: its drop removes the one `/dev/shm` segment iceoryx2
/// keeps per file prefix by design, once every node of the test is gone.
pub struct ShmWorld {
    /// The test's temp dir (iceoryx2 root, a daemon's data dir).
    pub dir: tempfile::TempDir,
    /// iceoryx2 root path (in `dir`).
    pub root: PathBuf,
    /// iceoryx2 file prefix (also names the /dev/shm files).
    pub iox_prefix: String,
    /// orientd's service-name prefix (`--shm-prefix`).
    pub prefix: String,
}

impl ShmWorld {
    /// A new world; `tag` names its orientd service prefix.
    pub fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = tempfile::tempdir().expect("tempdir");
        let root = dir.path().join("iox");
        std::fs::create_dir_all(&root).expect("iceoryx2 root");
        let n = N.fetch_add(1, Ordering::Relaxed);
        Self {
            root,
            iox_prefix: format!("ot{}n{n}_", std::process::id()),
            prefix: format!("orientd-{tag}"),
            dir,
        }
    }

    /// The data dir of the test's daemon.
    pub fn data_dir(&self) -> PathBuf {
        self.dir.path().join("data")
    }

    /// `orientd` flags that put its services in this world.
    pub fn args(&self) -> Vec<String> {
        vec![
            "--shm-prefix".into(),
            self.prefix.clone(),
            "--shm-iox-root".into(),
            self.root.display().to_string(),
            "--shm-iox-prefix".into(),
            self.iox_prefix.clone(),
        ]
    }

    /// The adapter settings of an in-process daemon in this world, with a
    /// short tick and cleanup interval so that late-joiner and cleanup paths
    /// run quickly.
    pub fn shm_config(&self) -> ShmConfig {
        ShmConfig {
            prefix: self.prefix.clone(),
            iceoryx_root: Some(self.root.clone()),
            iceoryx_prefix: Some(self.iox_prefix.clone()),
            tick: Duration::from_millis(20),
            cleanup_interval: Duration::from_millis(100),
            ..ShmConfig::default()
        }
    }

    /// The iceoryx2 config of a node in the test itself.
    pub fn iox_config(&self) -> Config {
        let mut c = Config::default();
        let root = format!("{}/", self.root.display());
        c.global
            .set_root_path(&Path::new(root.as_bytes()).expect("root path"));
        c.global.prefix = FileName::new(self.iox_prefix.as_bytes()).expect("file prefix");
        c
    }

    /// orientd's service names in this world.
    pub fn names(&self) -> ServiceNames {
        ServiceNames::new(&self.prefix)
    }

    /// Environment for child processes (`clients/python` and
    /// `orient-shm-tool` read these).
    pub fn env(&self) -> Vec<(String, String)> {
        vec![
            ("ORIENTD_SHM_PREFIX".into(), self.prefix.clone()),
            ("IOX2_ROOT".into(), format!("{}/", self.root.display())),
            ("IOX2_PREFIX".into(), self.iox_prefix.clone()),
        ]
    }
}

impl Drop for ShmWorld {
    fn drop(&mut self) {
        for f in dev_shm_files(&self.iox_prefix) {
            let _ = std::fs::remove_file(f);
        }
    }
}

/// The files in `/dev/shm` whose names start with `prefix` (an iceoryx2 file
/// prefix: its shared-memory segments).
pub fn dev_shm_files(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

/// Counts what the adapter reports through its hook.
#[derive(Default)]
pub struct Hooks {
    /// Samples accepted.
    pub accepted: AtomicU64,
    /// `(reason, samples)` of each rejection.
    pub rejected: parking_lot::Mutex<Vec<(&'static str, u64)>>,
}

impl ShmHooks for Hooks {
    fn accepted(&self, n: u64) {
        self.accepted.fetch_add(n, Ordering::Relaxed);
    }
    fn rejected(&self, reason: &'static str, n: u64) {
        self.rejected.lock().push((reason, n));
    }
}

/// Engine + adapter in this process.
pub struct Daemon {
    /// The engine.
    pub engine: Arc<Engine>,
    /// The running adapter (`None` once stopped).
    pub shm: Option<ShmHandle>,
    /// What the adapter reported.
    pub hooks: Arc<Hooks>,
}

impl Daemon {
    /// Starts engine and adapter in `world`.
    pub fn start(world: &ShmWorld) -> Self {
        Self::start_with(world.shm_config())
    }

    /// Starts engine and adapter with these settings.
    pub fn start_with(config: ShmConfig) -> Self {
        let (sink, pending) = orient_shm::prepare(config).expect("prepare");
        let engine = Arc::new(Engine::new(EngineConfig::default(), vec![sink]));
        let hooks = Arc::new(Hooks::default());
        let shm = pending.start(engine.clone(), hooks.clone()).expect("start");
        Self {
            engine,
            shm: Some(shm),
            hooks,
        }
    }

    /// Creates (or replaces) stream `id`; returns its `shm_key`.
    pub fn create(&self, id: &str, raw: &RawStreamConfig) -> u64 {
        let (v, _) = self
            .engine
            .put(&StreamId::parse(id).unwrap(), raw)
            .expect("create stream");
        v.shm_key
    }

    /// The adapter's statistics.
    pub fn stats(&self) -> orient_shm::ShmStats {
        self.shm.as_ref().unwrap().stats()
    }

    /// Shuts the adapter down (the engine stays).
    pub fn stop(&mut self) {
        if let Some(s) = self.shm.take() {
            s.shutdown();
        }
    }
}

/// A client node in `world` (signal handling off: the test owns signals).
pub fn node(world: &ShmWorld, name: &str) -> Node<ipc::Service> {
    NodeBuilder::new()
        .name(&NodeName::new(name).unwrap())
        .config(&world.iox_config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("client node")
}

/// Retries `f` until it gives `Some` (services appear asynchronously).
pub fn eventually<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A sample client: publisher + notifier on `{prefix}/v1/gyro` and on
/// `{prefix}/v1/samples` (v1.1), subscriber on the results.
pub struct GyroClient {
    /// The client's node.
    pub node: Node<ipc::Service>,
    /// Publisher on `{prefix}/v1/gyro`.
    pub publisher: Publisher<ipc::Service, [GyroSample], GyroBatchHeader>,
    /// Its notifier.
    pub notifier: Notifier<ipc::Service>,
    /// Publisher on `{prefix}/v1/samples`.
    pub sensor: Publisher<ipc::Service, [SensorSample], GyroBatchHeader>,
    /// Its notifier.
    pub sensor_notifier: Notifier<ipc::Service>,
    /// Subscriber on `{prefix}/v1/results`.
    pub results: Subscriber<ipc::Service, IngestResult, ()>,
}

/// The v1.1 wire form of a sample (flags from which readings it has).
pub fn sensor_sample(s: &Sample) -> SensorSample {
    let flag = |on: bool, f: u32| if on { f } else { 0 };
    SensorSample {
        t_ns: s.t_ns,
        flags: flag(s.acc.is_some(), SAMPLE_HAS_ACC) | flag(s.mag.is_some(), SAMPLE_HAS_MAG),
        reserved: 0,
        gyro: s.gyro,
        acc: s.acc.unwrap_or_default(),
        mag: s.mag.unwrap_or_default(),
    }
}

/// A publisher of sample batches (`[T]` with the batch header) on `service`,
/// with its notifier; `what` names the service in errors.
fn batch_publisher<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    service: &str,
    max_batch: usize,
    what: &str,
) -> (
    Publisher<ipc::Service, [T], GyroBatchHeader>,
    Notifier<ipc::Service>,
) {
    let name = ServiceName::new(service).unwrap();
    let publisher = node
        .service_builder(&name)
        .publish_subscribe::<[T]>()
        .user_header::<GyroBatchHeader>()
        .open()
        .unwrap_or_else(|e| panic!("open the {what} service (is the daemon up?): {e:?}"))
        .publisher_builder()
        .initial_max_slice_len(max_batch)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .unwrap_or_else(|e| panic!("{what} publisher: {e:?}"));
    let notifier = node
        .service_builder(&name)
        .event()
        .open()
        .unwrap_or_else(|e| panic!("open the {what} event service: {e:?}"))
        .notifier_builder()
        .create()
        .unwrap_or_else(|e| panic!("{what} notifier: {e:?}"));
    (publisher, notifier)
}

impl GyroClient {
    /// Opens the daemon's ingest services for batches of up to `max_batch` samples.
    pub fn new(world: &ShmWorld, max_batch: usize) -> Self {
        let node = node(world, "test-gyro-client");
        let names = world.names();
        // open(), not create: the daemon owns the services and their settings.
        let (publisher, notifier) = batch_publisher(&node, &names.gyro(), max_batch, "gyro");
        let (sensor, sensor_notifier) =
            batch_publisher(&node, &names.samples(), max_batch, "samples");
        let results = node
            .service_builder(&ServiceName::new(&names.results()).unwrap())
            .publish_subscribe::<IngestResult>()
            .open()
            .expect("open results service")
            .subscriber_builder()
            .create()
            .expect("results subscriber");
        Self {
            node,
            publisher,
            notifier,
            sensor,
            sensor_notifier,
            results,
        }
    }

    /// Publishes one batch on `{prefix}/v1/samples` as given (flags and all);
    /// returns the number of daemons it reached.
    pub fn send_sensor_raw(&self, shm_key: u64, batch_seq: u64, samples: &[SensorSample]) -> usize {
        let mut s = self
            .sensor
            .loan_slice_uninit(samples.len())
            .expect("loan a batch");
        *s.user_header_mut() = GyroBatchHeader { shm_key, batch_seq };
        let n = s
            .write_from_fn(|i| samples[i])
            .send()
            .expect("send a batch");
        self.sensor_notifier.notify().expect("notify");
        n
    }

    /// Publishes one batch on `{prefix}/v1/samples` (acc and mag where present).
    pub fn send_sensor(&self, shm_key: u64, batch_seq: u64, samples: &[Sample]) -> usize {
        let wire: Vec<SensorSample> = samples.iter().map(sensor_sample).collect();
        self.send_sensor_raw(shm_key, batch_seq, &wire)
    }

    /// Publishes one batch; returns the number of subscribers (daemons) it reached.
    pub fn send(&self, shm_key: u64, batch_seq: u64, samples: &[Sample]) -> usize {
        let mut s = self
            .publisher
            .loan_slice_uninit(samples.len())
            .expect("loan a batch");
        *s.user_header_mut() = GyroBatchHeader { shm_key, batch_seq };
        let s = s.write_from_fn(|i| GyroSample {
            t_ns: samples[i].t_ns,
            gyro: samples[i].gyro,
        });
        let n = s.send().expect("send a batch");
        self.notifier.notify().expect("notify");
        n
    }

    /// Waits for the result of batch `batch_seq` (results of others are skipped).
    pub fn result(&self, batch_seq: u64) -> IngestResult {
        eventually(&format!("the result of batch {batch_seq}"), || {
            while let Some(r) = self.results.receive().expect("receive result") {
                if r.batch_seq == batch_seq {
                    return Some(*r);
                }
            }
            None
        })
    }
}

/// A subscriber with its event listener, on one of the daemon's services.
pub struct Listening<T: Debug + ZeroCopySend + Copy + 'static> {
    /// The client's node.
    pub node: Node<ipc::Service>,
    /// The subscriber.
    pub subscriber: Subscriber<ipc::Service, T, ()>,
    /// Its event listener.
    pub listener: Listener<ipc::Service>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Listening<T> {
    /// Opens `service` (`what` names it in errors), retrying until the
    /// daemon created it; the listener first, so the wake that follows the
    /// history handover finds it.
    pub fn open(world: &ShmWorld, node_name: &str, service: &str, what: &str) -> Self {
        let node = node(world, node_name);
        let name = ServiceName::new(service).unwrap();
        let listener = eventually(&format!("the {what} event service"), || {
            node.service_builder(&name).event().open().ok()
        })
        .listener_builder()
        .create()
        .expect("listener");
        let subscriber = eventually(&format!("the {what} service"), || {
            node.service_builder(&name)
                .publish_subscribe::<T>()
                .open()
                .ok()
        })
        .subscriber_builder()
        .create()
        .expect("subscriber");
        Self {
            node,
            subscriber,
            listener,
        }
    }

    /// Everything buffered now.
    pub fn drain(&self) -> Vec<T> {
        let mut v = Vec::new();
        while let Some(m) = self.subscriber.receive().expect("receive") {
            v.push(*m);
        }
        v
    }

    /// Waits on the event until `done` holds for everything received so far
    /// (passed in arrival order); returns it all.
    pub fn collect_until(&self, what: &str, mut done: impl FnMut(&[T]) -> bool) -> Vec<T> {
        let start = Instant::now();
        let mut all = Vec::new();
        loop {
            all.extend(self.drain());
            if done(&all) {
                return all;
            }
            assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}");
            let _ = self
                .listener
                .timed_wait(|_| {}, Duration::from_millis(200))
                .expect("wait on the event");
        }
    }

    /// Waits (on the event, not polling) until a message satisfying `f`
    /// arrives; returns the first such (what came before it is dropped).
    pub fn wait_for(&self, what: &str, mut f: impl FnMut(&T) -> bool) -> T {
        let (mut found, mut seen) = (None, 0);
        self.collect_until(what, |all| {
            // Each message is looked at once, in arrival order.
            found = all[seen..].iter().find(|m| f(m)).copied();
            seen = all.len();
            found.is_some()
        });
        found.expect("collect_until returns once found")
    }
}

/// An attitude subscriber: one stream's service, or every stream's.
pub type AttitudeClient = Listening<Attitude>;

impl AttitudeClient {
    /// One stream's service (`{prefix}/v1/attitude/{key}`), retrying until
    /// the daemon created it.
    pub fn new(world: &ShmWorld, shm_key: u64) -> Self {
        Listening::open(
            world,
            "test-attitude-client",
            &world.names().attitude(shm_key),
            "attitude",
        )
    }

    /// `{prefix}/v1/attitudes`, every stream's updates (the daemon creates
    /// it at start).
    pub fn all_streams(world: &ShmWorld) -> Self {
        Listening::open(
            world,
            "test-all-client",
            &world.names().attitudes(),
            "attitudes",
        )
    }
}

/// A subscriber on `{prefix}/v1/estimates` (v1.1: every stream's updates
/// with their estimate).
pub type EstimatesClient = Listening<EstimatedAttitude>;

impl EstimatesClient {
    /// Opens the service (the daemon creates it at start).
    pub fn new(world: &ShmWorld) -> Self {
        Listening::open(
            world,
            "test-estimates-client",
            &world.names().estimates(),
            "estimates",
        )
    }
}

/// The attitude message the contract implies for the stream's current state
/// (computed here from the engine's view with orient-core, independently of
/// the adapter's own conversion).
pub fn expected_message(engine: &Engine, id: &str) -> Attitude {
    use orient_core::rotation::to_matrix;
    let a = engine.attitude(id).unwrap();
    let key = engine.view(id).unwrap().shm_key;
    let m = to_matrix(&a.attitude);
    let b = a.body;
    let f = orient_core::fictitious_forces(
        b.mass_kg,
        &a.body_rate,
        &a.body_angular_acceleration,
        &b.point_m,
        &b.point_velocity_mps,
    );
    let v = |x: orient_core::Vec3| [x[0], x[1], x[2]];
    Attitude {
        shm_key: key,
        t_ns: a.t_ns.unwrap_or(0),
        samples: a.samples,
        flags: u32::from(a.t_ns.is_some()),
        reserved: 0,
        quaternion: orient_core::quat::to_xyzw(&a.attitude),
        matrix: std::array::from_fn(|i| m[(i / 3, i % 3)]),
        angular_velocity: v(a.body_rate),
        angular_acceleration: v(a.body_angular_acceleration),
        centrifugal: v(f.centrifugal),
        coriolis: v(f.coriolis),
        euler: v(f.euler),
        total: v(f.total),
    }
}

/// `n` samples every `dt_ms` from `t0_ms`, with a rate that ramps (so the
/// angular acceleration and all forces are non-zero).
pub fn ramp(t0_ms: u64, n: usize, dt_ms: u64) -> Vec<Sample> {
    (0..n as u64)
        .map(|k| {
            let t = (t0_ms + k * dt_ms) as f64 * 1e-3;
            Sample::gyro(
                (t0_ms + k * dt_ms) * 1_000_000,
                [0.2 + 0.5 * t, -0.3 + 0.1 * t, 0.7 - 0.2 * t],
            )
        })
        .collect()
}

/// A stream config with a body whose forces are all non-zero.
pub fn body_config() -> RawStreamConfig {
    RawStreamConfig {
        body: Some(orient_engine::RawBody {
            mass: Some(2.5),
            point: Some([0.3, -0.2, 0.1]),
            point_velocity: Some([0.0, 0.4, -0.1]),
        }),
        ..RawStreamConfig::default()
    }
}
