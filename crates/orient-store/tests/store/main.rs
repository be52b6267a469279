//! orient-store's integration tests, one test binary: the store on its own
//! (`records`), incremental history persistence, round trips through the
//! store, and group commit. The kill -9 test (a child process killed
//! mid-write) is a system test (`tests/system/store_crash.rs`, which shares
//! `common.rs`).

mod common;

mod group_commit;
mod incremental;
mod records;
mod roundtrip;
