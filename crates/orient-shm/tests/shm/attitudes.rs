//! Attitudes out over shared memory: every update is published with the
//! contract's numbers, late joiners get the latest value and a wake, a
//! subscriber that never reads does not slow ingest, replaced and deleted
//! streams behave, and an adapter restart is survived by running clients.

use orient_engine::RawStreamConfig;
use orient_testkit::shm;
use orient_testkit::shm::{
    AttitudeClient, Daemon, GyroClient, ShmWorld, TIMEOUT, body_config, eventually,
    expected_message, ramp,
};
use orient_wire::shm::{ATTITUDE_HAS_T, STATUS_ACCEPTED};
use std::time::{Duration, Instant};

#[test]
fn every_update_is_published_with_the_engines_numbers() {
    let iox = ShmWorld::new("every-update");
    let d = Daemon::start(&iox);
    let key = d.create("imu", &body_config());
    let client = GyroClient::new(&iox, 64);
    // First batch creates the stream's attitude service.
    assert_eq!(client.send(key, 1, &ramp(0, 1, 10)), 1);
    assert_eq!(client.result(1).status, STATUS_ACCEPTED);
    let sub = AttitudeClient::new(&iox, key);
    // The late joiner gets the latest value (history 1) ...
    let first = sub.wait_for("the history sample", |a| a.samples == 1);
    assert_eq!(first.flags, ATTITUDE_HAS_T);
    // ... and then every update, one per batch, in order.
    let mut seq = 1;
    for b in 0..10u64 {
        seq += 1;
        client.send(key, seq, &ramp(10 + b * 50, 5, 10));
        assert_eq!(client.result(seq).status, STATUS_ACCEPTED);
        let want = 1 + 5 * (b + 1);
        let got = sub.wait_for(&format!("update {b}"), |a| a.samples >= want);
        assert_eq!(got.samples, want, "an update was skipped or merged");
        assert_eq!(got, expected_message(&d.engine, "imu"));
    }
    // The forces really are exercised.
    let last = expected_message(&d.engine, "imu");
    for f in [
        last.centrifugal,
        last.coriolis,
        last.euler,
        last.angular_acceleration,
    ] {
        assert!(f.iter().any(|x| x.abs() > 1e-6), "{f:?}");
    }
}

#[test]
fn late_joiner_gets_latest_value_and_a_wake() {
    let iox = ShmWorld::new("late-joiner");
    let d = Daemon::start(&iox);
    let key = d.create("late", &body_config());
    let client = GyroClient::new(&iox, 64);
    for seq in 1..=5 {
        client.send(key, seq, &ramp(seq * 100, 4, 10));
        client.result(seq);
    }
    let sub = AttitudeClient::new(&iox, key);
    // Wait on the event alone: the daemon notifies a new subscriber after
    // handing it the history, so this returns without any further ingest.
    let start = Instant::now();
    let got = loop {
        if let Some(a) = sub.drain().pop() {
            break a;
        }
        assert!(start.elapsed() < TIMEOUT, "no history delivered");
        sub.listener
            .timed_wait(|_| {}, Duration::from_secs(5))
            .expect("wait");
    };
    assert_eq!(got, expected_message(&d.engine, "late"));
    assert_eq!(got.samples, 20);
}

#[test]
fn a_subscriber_that_never_reads_does_not_hold_up_ingest() {
    let iox = ShmWorld::new("stuck-sub");
    let d = Daemon::start(&iox);
    let key = d.create("busy", &RawStreamConfig::default());
    let client = GyroClient::new(&iox, 16);
    client.send(key, 1, &ramp(0, 1, 1));
    client.result(1);
    let stuck = AttitudeClient::new(&iox, key); // never reads until the end
    let n = 2_000u64;
    for seq in 2..=n {
        // The gyro service has overflow off: when the daemon's buffer for us
        // is full, send reports 0 recipients and we retry (nothing is lost).
        while client.send(key, seq, &ramp(seq, 1, 1)) == 0 {
            std::thread::sleep(Duration::from_micros(200));
        }
        if seq % 200 == 0 || seq == n {
            assert_eq!(client.result(seq).status, STATUS_ACCEPTED);
        }
    }
    assert_eq!(d.engine.view("busy").unwrap().counters.accepted, n);
    // Its buffer overflowed (oldest dropped); it still ends on the latest.
    let got = stuck.wait_for("the latest", |a| a.samples == n);
    assert_eq!(got, expected_message(&d.engine, "busy"));
    assert!(d.stats().attitudes_published >= n);
}

#[test]
fn replace_resets_and_delete_removes_the_service() {
    let iox = ShmWorld::new("replace-delete");
    let d = Daemon::start(&iox);
    let key = d.create("r", &RawStreamConfig::default());
    let client = GyroClient::new(&iox, 16);
    client.send(key, 1, &ramp(0, 3, 10));
    client.result(1);
    let sub = AttitudeClient::new(&iox, key);
    sub.wait_for("3 samples", |a| a.samples == 3);
    // Replace: same key, reset state, t_ns invalid.
    assert_eq!(d.create("r", &RawStreamConfig::default()), key);
    let reset = sub.wait_for("the reset", |a| a.samples == 0);
    assert_eq!(reset.flags & ATTITUDE_HAS_T, 0);
    assert_eq!(reset.quaternion, [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(d.stats().attitude_services, 1);
    d.engine.delete("r").unwrap();
    eventually("the service to be dropped", || {
        (d.stats().attitude_services == 0).then_some(())
    });
    // Batches for the deleted stream are now for an unknown key.
    client.send(key, 2, &ramp(100, 1, 10));
    assert_eq!(
        client.result(2).status,
        orient_wire::shm::STATUS_UNKNOWN_STREAM
    );
}

#[test]
fn clients_survive_an_adapter_restart() {
    let iox = ShmWorld::new("restart");
    let mut d = Daemon::start(&iox);
    let key = d.create("keep", &RawStreamConfig::default());
    let client = GyroClient::new(&iox, 16);
    client.send(key, 1, &ramp(0, 2, 10));
    client.result(1);
    let sub = AttitudeClient::new(&iox, key);
    sub.wait_for("2 samples", |a| a.samples == 2);

    // Restart: a new engine (as if restored from disk) and a new adapter on
    // the same prefix; the clients keep their ports. (The old sink, and with
    // it the daemon's wake notifier, goes with the old engine.)
    d.stop();
    drop(d);
    let d2 = Daemon::start(&iox);
    assert_eq!(d2.create("keep", &RawStreamConfig::default()), key);
    // The same publisher reaches the new daemon (retry while it connects).
    eventually("the new daemon to take a batch", || {
        (client.send(key, 2, &ramp(100, 3, 10)) == 1).then_some(())
    });
    assert_eq!(client.result(2).status, STATUS_ACCEPTED);
    // And the same subscriber hears the new daemon.
    let a = sub.wait_for("the new daemon's attitude", |a| a.samples == 3);
    assert_eq!(a, expected_message(&d2.engine, "keep"));
}

#[test]
fn a_second_daemon_on_the_same_prefix_is_refused() {
    let iox = ShmWorld::new("twice");
    let _d = Daemon::start(&iox);
    let err = orient_shm::prepare(iox.shm_config())
        .err()
        .expect("a second adapter must not start");
    assert!(
        err.to_string().contains("another daemon"),
        "unhelpful error: {err}"
    );
}

/// `{prefix}/v1/estimates` (v1.1) carries every update of every stream: the
/// attitude message and the estimate fields, with the engine's numbers.
#[test]
fn estimates_carry_the_attitude_and_the_estimate() {
    use orient_engine::EstimatorKind;
    use orient_wire::shm::{
        ESTIMATE_HAS_BIAS_SIGMA, ESTIMATE_HAS_COVARIANCE, ESTIMATE_MAG_DISTURBED, ESTIMATE_REST,
    };
    let iox = ShmWorld::new("estimates");
    let d = Daemon::start(&iox);
    let raw = RawStreamConfig {
        estimator: Some(EstimatorKind::Marg),
        ..body_config()
    };
    let key = d.create("marg", &raw);
    let sub = shm::EstimatesClient::new(&iox);
    let client = GyroClient::new(&iox, 64);
    let samples: Vec<_> = ramp(0, 40, 10)
        .into_iter()
        .enumerate()
        .map(|(k, mut s)| {
            s.acc = Some([0.1, -0.2, 9.8]);
            s.mag = (k % 3 == 0).then_some([1.0, 20.0, -40.0]);
            s
        })
        .collect();
    assert_eq!(client.send_sensor(key, 1, &samples), 1);
    assert_eq!(client.result(1).status, STATUS_ACCEPTED);
    let got = sub.wait_for("the marg update", |e| {
        e.attitude.shm_key == key && e.attitude.samples == 40
    });
    assert_eq!(got.attitude, expected_message(&d.engine, "marg"));
    let e = d
        .engine
        .attitude("marg")
        .unwrap()
        .estimate
        .expect("an estimate");
    let flag = |on: bool, f: u32| if on { f } else { 0 };
    assert_eq!(
        got.flags,
        flag(e.rest, ESTIMATE_REST)
            | flag(e.mag_disturbed, ESTIMATE_MAG_DISTURBED)
            | flag(e.gyro_bias_sigma.is_some(), ESTIMATE_HAS_BIAS_SIGMA)
            | flag(e.orientation_covariance.is_some(), ESTIMATE_HAS_COVARIANCE)
    );
    // A marg stream estimates its bias and keeps a covariance.
    assert_ne!(got.flags & ESTIMATE_HAS_BIAS_SIGMA, 0);
    assert_ne!(got.flags & ESTIMATE_HAS_COVARIANCE, 0);
    assert_eq!(got.gyro_bias, <[f64; 3]>::from(e.gyro_bias));
    assert_eq!(Some(got.gyro_bias_sigma), e.gyro_bias_sigma);
    assert_eq!(Some(got.orientation_covariance), e.orientation_covariance);
    assert_eq!(got.reserved, 0);
}
