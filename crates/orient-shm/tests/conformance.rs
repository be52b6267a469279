//! The ingestion conformance table (`orient_shm::conformance`) over shared
//! memory: every batch's outcome is read back from the results service, the
//! stream's counters from the engine, and its final state is compared with a
//! reference engine fed only the accepted batches.

mod common;

use common::{Daemon, GyroClient, Iox};
use orient_engine::{Engine, EngineConfig, RejectReason, StreamId};
use orient_shm::conformance::{Expect, Target, UNKNOWN_KEY, cases};
use orient_shm::{ShmConfig, UNKNOWN_STREAM};
use orient_wire::shm::{NO_INDEX, STATUS_ACCEPTED};

#[test]
fn conformance_cases_over_shared_memory() {
    let iox = Iox::new("conformance");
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
    for case in cases() {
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
            assert_eq!(
                client.send(target, seq, &b.samples),
                1,
                "{at}: not delivered"
            );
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
