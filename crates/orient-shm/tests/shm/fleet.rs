//! Many streams over shared memory: one service carries every stream's
//! attitudes, per-stream services stop at their limit (and the rest of the
//! fleet is still published), thousands of new streams get their services
//! opened without losing an update, and a results listener is woken.

use iceoryx2::prelude::*;
use orient_engine::RawStreamConfig;
use orient_testkit::shm;
use orient_testkit::shm::{
    AttitudeClient, Daemon, GyroClient, ShmWorld, eventually, expected_message, ramp,
};
use orient_wire::shm::STATUS_ACCEPTED;
use std::collections::HashMap;
use std::time::Duration;

#[test]
fn the_all_streams_service_carries_every_update_of_every_stream_in_order() {
    let iox = ShmWorld::new("all-streams");
    let d = Daemon::start(&iox);
    let all = AttitudeClient::all_streams(&iox);
    let ids = ["a", "b", "c"];
    let keys: Vec<u64> = ids
        .iter()
        .map(|id| d.create(id, &shm::body_config()))
        .collect();
    let client = GyroClient::new(&iox, 16);
    let mut seq = 0;
    for round in 0..4u64 {
        for &key in &keys {
            seq += 1;
            client.send(key, seq, &ramp(round * 100, 3, 10));
            assert_eq!(client.result(seq).status, STATUS_ACCEPTED);
        }
    }
    let got = all.collect_until("4 updates of 3 streams", |v| {
        keys.iter()
            .all(|k| v.iter().any(|a| a.shm_key == *k && a.samples == 12))
    });
    for (id, key) in ids.iter().zip(&keys) {
        let mine: Vec<u64> = got
            .iter()
            .filter(|a| a.shm_key == *key)
            .map(|a| a.samples)
            .collect();
        // Every batch, in order (creating a stream is not an update).
        assert_eq!(mine, [3, 6, 9, 12], "stream {id}");
        let last = got.iter().rev().find(|a| a.shm_key == *key).unwrap();
        assert_eq!(*last, expected_message(&d.engine, id));
    }
    assert_eq!(d.stats().attitudes_multiplexed, got.len() as u64);
}

#[test]
fn streams_beyond_the_service_limit_are_still_on_the_all_streams_service() {
    let iox = ShmWorld::new("limit");
    let d = Daemon::start_with(orient_shm::ShmConfig {
        max_attitude_services: 2,
        ..iox.shm_config()
    });
    assert_eq!(d.stats().attitude_services_limit, 2);
    let all = AttitudeClient::all_streams(&iox);
    let client = GyroClient::new(&iox, 16);
    let keys: Vec<u64> = (0..5)
        .map(|i| d.create(&format!("s{i}"), &RawStreamConfig::default()))
        .collect();
    for (i, &key) in keys.iter().enumerate() {
        client.send(key, i as u64 + 1, &ramp(0, 2, 10));
        assert_eq!(client.result(i as u64 + 1).status, STATUS_ACCEPTED);
    }
    let got = all.collect_until("every stream's batch", |v| {
        keys.iter()
            .all(|k| v.iter().any(|a| a.shm_key == *k && a.samples == 2))
    });
    assert!(got.iter().all(|a| keys.contains(&a.shm_key)));
    eventually("two per-stream services", || {
        (d.stats().attitude_services == 2).then_some(())
    });
    let s = d.stats();
    assert!(s.attitude_refused >= 3, "{s:?}");
    assert_eq!(s.attitude_errors, 0, "{s:?}");
    // Exactly two streams have a service of their own; the others none.
    let node = shm::node(&iox, "probe");
    let with_service = keys
        .iter()
        .filter(|&&k| {
            node.service_builder(&ServiceName::new(&iox.names().attitude(k)).unwrap())
                .publish_subscribe::<orient_wire::shm::Attitude>()
                .open()
                .is_ok()
        })
        .count();
    assert_eq!(with_service, 2);
}

#[test]
fn a_thousand_new_streams_get_their_services_without_losing_an_update() {
    let iox = ShmWorld::new("thousand");
    let d = Daemon::start(&iox);
    let n = 1000usize;
    let keys: Vec<u64> = (0..n)
        .map(|i| d.create(&format!("f{i}"), &RawStreamConfig::default()))
        .collect();
    let all = AttitudeClient::all_streams(&iox);
    let client = GyroClient::new(&iox, 16);
    // One batch per stream, as fast as the daemon takes them.
    for (i, &key) in keys.iter().enumerate() {
        while client.send(key, i as u64 + 1, &ramp(0, 1, 10)) == 0 {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    let mut results = HashMap::new();
    eventually("every result", || {
        while let Some(r) = client.results.receive().unwrap() {
            results.insert(r.batch_seq, r.status);
        }
        (results.len() == n).then_some(())
    });
    assert!(results.values().all(|&s| s == STATUS_ACCEPTED));
    // Every stream's update reached the all-streams subscriber (its buffer
    // of 1024 holds all 1000).
    let got = all.collect_until("every stream's update", |v| {
        v.iter().filter(|a| a.samples == 1).count() == n
    });
    assert_eq!(got.iter().filter(|a| a.samples == 1).count(), n);
    // The per-stream services are opened in the background, up to the limit,
    // each with the stream's latest attitude as its history.
    let want = n.min(d.stats().attitude_services_limit as usize) as u64;
    eventually("the per-stream services", || {
        (d.stats().attitude_services == want).then_some(())
    });
    assert_eq!(d.stats().attitude_errors, 0);
    if want > 0 {
        let sub = AttitudeClient::new(&iox, keys[0]);
        let a = sub.wait_for("the history", |a| a.samples == 1);
        assert_eq!(a, expected_message(&d.engine, "f0"));
    }
}

#[test]
fn a_results_listener_is_woken_after_each_pass() {
    let iox = ShmWorld::new("results-event");
    let d = Daemon::start(&iox);
    let key = d.create("r", &RawStreamConfig::default());
    let client = GyroClient::new(&iox, 16);
    let node = shm::node(&iox, "results-listener");
    let listener = node
        .service_builder(&ServiceName::new(&iox.names().results()).unwrap())
        .event()
        .open()
        .expect("the results event service exists from the start")
        .listener_builder()
        .create()
        .unwrap();
    for seq in 1..=3 {
        client.send(key, seq, &ramp(seq * 100, 2, 10));
        // Woken (the callback sees an event id) rather than timed out; the
        // result is there when the wake comes.
        let mut woken = 0;
        listener.timed_wait(|_| woken += 1, shm::TIMEOUT).unwrap();
        assert!(woken > 0, "no results event for batch {seq}");
        let r = client
            .results
            .receive()
            .unwrap()
            .expect("the result after the wake");
        assert_eq!((r.batch_seq, r.status), (seq, STATUS_ACCEPTED));
    }
}

#[test]
fn a_stream_deleted_and_recreated_while_its_service_opens_ends_with_one_current_service() {
    let iox = ShmWorld::new("recreate");
    let d = Daemon::start(&iox);
    let client = GyroClient::new(&iox, 16);
    for round in 0..5u64 {
        let key = d.create("x", &RawStreamConfig::default());
        let seq = round * 2 + 1;
        client.send(key, seq, &ramp(0, 2, 10));
        assert_eq!(client.result(seq).status, STATUS_ACCEPTED);
        // Gone and back before (or while) its service opens.
        d.engine.delete("x").unwrap();
        assert_eq!(d.create("x", &RawStreamConfig::default()), key);
        client.send(key, seq + 1, &ramp(0, 3, 10));
        assert_eq!(client.result(seq + 1).status, STATUS_ACCEPTED);
        eventually("one service for the stream", || {
            (d.stats().attitude_services == 1).then_some(())
        });
        let sub = AttitudeClient::new(&iox, key);
        let a = sub.wait_for("the re-created stream's attitude", |a| a.samples == 3);
        assert_eq!(a, expected_message(&d.engine, "x"));
        drop(sub);
        d.engine.delete("x").unwrap();
        eventually("no service", || {
            (d.stats().attitude_services == 0).then_some(())
        });
    }
    assert_eq!(d.stats().attitude_errors, 0);
}

#[test]
fn an_update_that_arrives_after_a_newer_one_of_its_stream_is_not_published() {
    // Two threads changing one stream notify the sinks after the stream's
    // lock: the later change can arrive first. Driven here through the sink
    // directly, with the engine's change numbers out of order.
    let iox = ShmWorld::new("order");
    let (sink, pending) = orient_shm::prepare(iox.shm_config()).expect("prepare");
    let engine = std::sync::Arc::new(orient_engine::Engine::new(
        orient_engine::EngineConfig::default(),
        vec![sink.clone()],
    ));
    let shm = pending
        .start(engine.clone(), std::sync::Arc::new(()))
        .expect("start");
    let all = AttitudeClient::all_streams(&iox);
    let (v, _) = engine
        .put(
            &orient_engine::StreamId::parse("o").unwrap(),
            &RawStreamConfig::default(),
        )
        .unwrap();
    let update = |change: u64, samples: u64| orient_engine::Update {
        id: "o",
        shm_key: v.shm_key,
        change,
        epoch: 1,
        config: v.config,
        view: orient_engine::AttitudeView {
            t_ns: Some(samples * 1000),
            attitude: orient_core::quat::quat(0.0, 0.0, 0.0, 1.0),
            body_rate: orient_core::Vec3::zeros(),
            body_angular_acceleration: orient_core::Vec3::zeros(),
            samples,
            body: orient_engine::Body::default(),
            estimate: None,
        },
    };
    sink.on_update(&update(10, 5));
    sink.on_update(&update(7, 3)); // older, arrives later
    sink.on_update(&update(11, 6));
    let got = all.collect_until("the newest", |v| v.iter().any(|a| a.samples == 6));
    let seen: Vec<u64> = got.iter().map(|a| a.samples).collect();
    assert_eq!(seen, [5, 6], "the older update must be dropped");
    assert!(shm.stats().attitudes_coalesced >= 1);
    shm.shutdown();
}
