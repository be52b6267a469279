//! In-process checks of the harness's library API (the system tests run the
//! binary). Being an integration test of this package, this target also
//! makes `cargo test --workspace` build the `orient-load` binary, which the
//! system tests in `tests/system` (replay, load_cli) run: without any
//! integration test here, a fresh clone's `cargo test` would not build it.

use orient_load::replay::stream_id_for_topic;

#[test]
fn ros_topics_map_to_valid_stream_ids() {
    assert_eq!(stream_id_for_topic("/imu/data"), "imu.data");
    assert_eq!(stream_id_for_topic("imu"), "imu");
    assert_eq!(stream_id_for_topic("/a b/ü"), "a_b._");
    assert_eq!(stream_id_for_topic("/"), "imu");
    let long = format!("/{}", "x".repeat(300));
    assert_eq!(stream_id_for_topic(&long).len(), 128);
}
