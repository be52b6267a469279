//! The ingestion conformance table (`orient_conformance`) over shared
//! memory: every batch's outcome is read back from the results service, the
//! stream's counters from the engine, and its final state is compared with a
//! reference engine fed only the accepted batches. Each case runs over the
//! v1.1 layout (`{prefix}/v1/samples`), and each case without acc/mag also
//! over the v1 one (`{prefix}/v1/gyro`), with the same outcomes.

use orient_conformance::{Expect, Target, UNKNOWN_KEY, cases};
use orient_engine::{Engine, EngineConfig, RejectReason, StreamId};
use orient_shm::{ShmConfig, UNKNOWN_STREAM};
use orient_testkit::shm;
use orient_testkit::shm::{Daemon, GyroClient, ShmWorld};
use orient_wire::shm::{NO_INDEX, STATUS_ACCEPTED};

#[test]
fn conformance_cases_over_shared_memory() {
    let iox = ShmWorld::new("conformance");
    let daemon = Daemon::start_with(ShmConfig {
        // The too-large case sends 100,001 samples (3.2 MB): keep the
        // client's segment (buffer × largest batch) small.
        ingest_buffer: 4,
        ..iox.shm_config()
    });
    let client = GyroClient::new(&iox, 1024);
    let mut seq = 0;
    let mut unknown_total = 0;
    let mut accepted_total = 0;
    let runs = cases().into_iter().flat_map(|case| {
        let v1 = (!case.batches.iter().any(|b| b.has_acc_or_mag())).then(|| (false, case.clone()));
        v1.into_iter().chain([(true, case)])
    });
    for (sensor, mut case) in runs {
        if sensor {
            // Its own stream: the v1 run of the case used the name.
            case.name = String::leak(format!("{}-v11", case.name));
        }
        let key = daemon.create(case.name, &case.config);
        let reference = Engine::new(EngineConfig::default(), vec![]);
        let id = StreamId::parse(case.name).unwrap();
        reference.put(&id, &case.config).unwrap();
        for (i, b) in case.batches.iter().enumerate() {
            seq += 1;
            let target = match b.target {
                Target::Stream => key,
                Target::Unknown => UNKNOWN_KEY,
            };
            let at = format!("{} batch {i}", case.name);
            let sent = if sensor {
                client.send_sensor(target, seq, &b.samples)
            } else {
                client.send(target, seq, &b.samples)
            };
            assert_eq!(sent, 1, "{at}: not delivered");
            let r = client.result(seq);
            assert_eq!(r.shm_key, target, "{at}");
            match b.expect {
                Expect::Accepted => {
                    assert_eq!(r.status, STATUS_ACCEPTED, "{at}: {r:?}");
                    assert_eq!(r.accepted, b.samples.len() as u64, "{at}");
                    assert_eq!(r.index, NO_INDEX, "{at}");
                    if let Some(last) = b.samples.last() {
                        assert_eq!(r.t_ns, last.t_ns, "{at}");
                    }
                    reference
                        .ingest(case.name, &b.samples)
                        .expect("reference accepts");
                }
                Expect::Rejected { reason, index } => {
                    assert_eq!(r.status, reason.shm_status(), "{at}: {r:?}");
                    assert_eq!(r.accepted, 0, "{at}");
                    let want = index.map_or(NO_INDEX, |i| u32::try_from(i).unwrap());
                    assert_eq!(r.index, want, "{at}");
                }
            }
        }
        let want = case.expected_counters();
        unknown_total += want.unknown_stream;
        accepted_total += want.accepted;
        let got = daemon.engine.view(case.name).unwrap();
        assert_eq!(got.counters.accepted, want.accepted, "{}", case.name);
        for (r, n) in got.counters.rejected_by_reason() {
            let expected = want
                .rejected
                .iter()
                .find(|(l, _)| *l == r.as_str())
                .map_or(0, |&(_, n)| n);
            assert_eq!(n, expected, "{}: rejected {}", case.name, r.as_str());
        }
        // Exactly the reference's state: rejected batches changed nothing.
        let want_view = reference.view(case.name).unwrap();
        assert_eq!(
            got.counters.accepted, want_view.counters.accepted,
            "{}",
            case.name
        );
        assert_eq!(got.counters.gaps, want_view.counters.gaps, "{}", case.name);
        assert_eq!(got.t_ns, want_view.t_ns, "{}", case.name);
        assert_eq!(
            daemon.engine.attitude(case.name).unwrap(),
            reference.attitude(case.name).unwrap(),
            "{}",
            case.name
        );
    }
    let stats = daemon.stats();
    assert_eq!(stats.rejected_for(UNKNOWN_STREAM), unknown_total);
    assert!(unknown_total > 0, "the table must exercise unknown keys");
    assert_eq!(stats.samples_accepted, accepted_total);
    assert_eq!(
        daemon
            .hooks
            .accepted
            .load(std::sync::atomic::Ordering::Relaxed),
        accepted_total
    );
    // The hook saw every rejection the stats count, reason by reason.
    let hooked = daemon.hooks.rejected.lock().clone();
    for (label, n) in &stats.rejected {
        let h: u64 = hooked
            .iter()
            .filter(|(l, _)| l == label)
            .map(|(_, n)| n)
            .sum();
        assert_eq!(h, *n, "hook total for {label}");
    }
    for r in RejectReason::ALL {
        assert!(
            stats.rejected.iter().any(|(l, _)| *l == r.as_str()),
            "stats list {}",
            r.as_str()
        );
    }
}

/// A v1.1 sample with a flag bit `proto/shm.md` does not define, or a
/// non-zero `reserved`, makes its whole batch malformed: status 5 with the
/// sample's index, counted per stream (reason `malformed`, every sample of the
/// batch), nothing applied; an unknown key is still reported as such.
#[test]
fn malformed_sensor_batches_are_rejected_whole_and_counted() {
    use orient_testkit::shm::sensor_sample;
    use orient_wire::shm::{STATUS_MALFORMED, STATUS_UNKNOWN_STREAM};
    let iox = ShmWorld::new("malformed");
    let daemon = Daemon::start(&iox);
    let client = GyroClient::new(&iox, 64);
    let raw = orient_engine::RawStreamConfig::default();
    let key = daemon.create("bad-flags", &raw);
    let reference = Engine::new(EngineConfig::default(), vec![]);
    reference
        .put(&StreamId::parse("bad-flags").unwrap(), &raw)
        .unwrap();
    let good: Vec<_> = shm::ramp(0, 4, 10);
    assert_eq!(client.send_sensor(key, 1, &good), 1);
    assert_eq!(client.result(1).status, STATUS_ACCEPTED);
    reference.ingest("bad-flags", &good).unwrap();
    let later = shm::ramp(100, 3, 10);
    let mut unknown_bit: Vec<_> = later.iter().map(sensor_sample).collect();
    unknown_bit[2].flags |= 4;
    let mut reserved: Vec<_> = later.iter().map(sensor_sample).collect();
    reserved[0].reserved = 1;
    for (seq, batch, index) in [(2, &unknown_bit, 2), (3, &reserved, 0)] {
        assert_eq!(client.send_sensor_raw(key, seq, batch), 1);
        let r = client.result(seq);
        assert_eq!(
            (r.status, r.index, r.accepted),
            (STATUS_MALFORMED, index, 0),
            "batch {seq}: {r:?}"
        );
    }
    assert_eq!(client.send_sensor_raw(UNKNOWN_KEY, 4, &unknown_bit), 1);
    let r = client.result(4);
    assert_eq!((r.status, r.index), (STATUS_UNKNOWN_STREAM, NO_INDEX));
    let got = daemon.engine.view("bad-flags").unwrap().counters;
    let by: Vec<_> = got
        .rejected_by_reason()
        .filter(|(_, n)| *n > 0)
        .map(|(r, n)| (r.as_str(), n))
        .collect();
    assert_eq!(by, [("malformed", 6)]);
    assert_eq!(daemon.stats().rejected_for("malformed"), 6);
    assert_eq!(daemon.stats().rejected_for(UNKNOWN_STREAM), 3);
    assert_eq!(
        daemon.engine.attitude("bad-flags").unwrap(),
        reference.attitude("bad-flags").unwrap()
    );
    // The same samples with valid flags are accepted afterwards.
    assert_eq!(client.send_sensor(key, 5, &later), 1);
    assert_eq!(client.result(5).status, STATUS_ACCEPTED);
}
