//! Shared-memory benchmark: ingest throughput (samples/s in batches) through
//! the adapter into the engine, and publish→attitude round-trip latency, next
//! to a bare iceoryx2 ping-pong with the same payload sizes (a 1-sample gyro
//! batch out, a 280-byte attitude back, events to wake both sides) in the same
//! run. Run: `cargo bench -p orient-shm --bench shm`.

use iceoryx2::prelude::*;
use orient_engine::{RawStreamConfig, Sample};
use orient_testkit::shm::{AttitudeClient, Daemon, GyroClient, ShmWorld, node};
use orient_wire::shm::{Attitude, GyroBatchHeader, GyroSample};
use std::time::{Duration, Instant};

fn samples(t0: u64, n: usize) -> Vec<Sample> {
    (0..n as u64)
        .map(|k| Sample::gyro(t0 + k * 1000, [0.1, -0.2, 0.3]))
        .collect()
}

fn ingest(batch: usize, total: usize) {
    let iox = ShmWorld::new("bench-ingest");
    let d = Daemon::start(&iox);
    let key = d.create("bench", &RawStreamConfig::default());
    let client = GyroClient::new(&iox, batch);
    let batches = total / batch;
    let start = Instant::now();
    let mut t = 1;
    for seq in 1..=batches as u64 {
        let s = samples(t, batch);
        t += batch as u64 * 1000;
        while client.send(key, seq, &s) == 0 {
            std::thread::yield_now();
        }
    }
    let r = client.result(batches as u64);
    let dt = start.elapsed();
    assert_eq!(r.status, 0);
    let n = (batches * batch) as f64;
    println!(
        "ingest  batch={batch:>5}  {:>10.0} samples/s  {:>8.0} batches/s  ({} samples in {:.3} s)",
        n / dt.as_secs_f64(),
        batches as f64 / dt.as_secs_f64(),
        batches * batch,
        dt.as_secs_f64()
    );
}

fn report(name: &str, mut v: Vec<Duration>) {
    v.sort();
    let p = |q: f64| v[((v.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e6;
    println!(
        "{name:<34} n={}  p50 {:>7.1} µs  p90 {:>7.1} µs  p99 {:>7.1} µs  max {:>8.1} µs",
        v.len(),
        p(0.5),
        p(0.9),
        p(0.99),
        p(1.0)
    );
}

/// Publish one sample, wait (on the event) for the attitude it causes: on the
/// stream's own service, or (`all`) on the all-streams service.
fn daemon_latency(n: usize, all: bool) -> Vec<Duration> {
    let iox = ShmWorld::new("bench-lat");
    let d = Daemon::start(&iox);
    let key = d.create("lat", &RawStreamConfig::default());
    let client = GyroClient::new(&iox, 1);
    let everyone = all.then(|| AttitudeClient::all_streams(&iox));
    client.send(key, 1, &samples(1, 1));
    let own = AttitudeClient::new(&iox, key);
    own.wait_for("warm-up", |a| a.samples == 1);
    let (subscriber, listener) = match &everyone {
        Some(c) => (&c.subscriber, &c.listener),
        None => (&own.subscriber, &own.listener),
    };
    while subscriber.receive().unwrap().is_some() {}
    let mut out = Vec::with_capacity(n);
    for k in 0..n as u64 {
        let want = k + 2;
        let start = Instant::now();
        client.send(key, want, &samples(want * 1000, 1));
        'wait: loop {
            while let Some(a) = subscriber.receive().unwrap() {
                if a.samples == want {
                    break 'wait;
                }
            }
            listener.blocking_wait(|_| {}).unwrap();
        }
        out.push(start.elapsed());
    }
    out
}

/// Bare iceoryx2: ping = 1-sample gyro slice + header, pong = Attitude, each
/// followed by an event notification, echoed by a thread that blocks on its listener.
fn baseline_latency(n: usize) -> Vec<Duration> {
    let iox = ShmWorld::new("bench-base");
    let ping = ServiceName::new("bench/ping").unwrap();
    let pong = ServiceName::new("bench/pong").unwrap();
    let ready = std::sync::Arc::new(std::sync::Barrier::new(2));
    let echo = {
        let ready = ready.clone();
        let cfg = iox.iox_config();
        std::thread::spawn(move || {
            let node = NodeBuilder::new()
                .config(&cfg)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .unwrap();
            let sub = node
                .service_builder(&ping)
                .publish_subscribe::<[GyroSample]>()
                .user_header::<GyroBatchHeader>()
                .open_or_create()
                .unwrap()
                .subscriber_builder()
                .create()
                .unwrap();
            let listener = node
                .service_builder(&ping)
                .event()
                .open_or_create()
                .unwrap()
                .listener_builder()
                .create()
                .unwrap();
            let publisher = node
                .service_builder(&pong)
                .publish_subscribe::<Attitude>()
                .open_or_create()
                .unwrap()
                .publisher_builder()
                .create()
                .unwrap();
            let notifier = node
                .service_builder(&pong)
                .event()
                .open_or_create()
                .unwrap()
                .notifier_builder()
                .create()
                .unwrap();
            ready.wait();
            let mut done = 0;
            while done < n + 1 {
                listener.blocking_wait(|_| {}).unwrap();
                while let Some(s) = sub.receive().unwrap() {
                    let a = Attitude {
                        samples: s.user_header().batch_seq,
                        t_ns: s.payload()[0].t_ns,
                        ..Attitude::default()
                    };
                    drop(s);
                    publisher.send_copy(a).unwrap();
                    notifier.notify().unwrap();
                    done += 1;
                }
            }
        })
    };
    let node = node(&iox, "bench-base-client");
    let publisher = node
        .service_builder(&ping)
        .publish_subscribe::<[GyroSample]>()
        .user_header::<GyroBatchHeader>()
        .open_or_create()
        .unwrap()
        .publisher_builder()
        .initial_max_slice_len(1)
        .create()
        .unwrap();
    let notifier = node
        .service_builder(&ping)
        .event()
        .open_or_create()
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();
    let sub = node
        .service_builder(&pong)
        .publish_subscribe::<Attitude>()
        .open_or_create()
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let listener = node
        .service_builder(&pong)
        .event()
        .open_or_create()
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    ready.wait();
    let mut out = Vec::with_capacity(n);
    for k in 0..=n as u64 {
        let start = Instant::now();
        let mut s = publisher.loan_slice_uninit(1).unwrap();
        *s.user_header_mut() = GyroBatchHeader {
            shm_key: 1,
            batch_seq: k,
        };
        let s = s.write_from_fn(|_| GyroSample {
            t_ns: k,
            gyro: [0.1, 0.2, 0.3],
        });
        s.send().unwrap();
        notifier.notify().unwrap();
        'wait: loop {
            while let Some(a) = sub.receive().unwrap() {
                if a.samples == k {
                    break 'wait;
                }
            }
            listener.blocking_wait(|_| {}).unwrap();
        }
        if k > 0 {
            out.push(start.elapsed());
        }
    }
    echo.join().unwrap();
    out
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    println!(
        "orient-shm bench: {} CPUs, {}",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        std::env::consts::ARCH
    );
    for (batch, total) in [(1, 100_000), (100, 2_000_000), (1000, 4_000_000)] {
        ingest(batch, total);
    }
    let n = 10_000;
    report("bare iceoryx2 ping-pong (baseline)", baseline_latency(n));
    report("orientd publish -> attitude", daemon_latency(n, false));
    report(
        "orientd ... -> all-streams service",
        daemon_latency(n, true),
    );
    report("bare iceoryx2 ping-pong (again)", baseline_latency(n));
}
