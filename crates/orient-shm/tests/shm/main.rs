//! orient-shm's integration tests, in process: an engine and the adapter in
//! this process (`orient_testkit::shm::Daemon`) and Rust clients written from
//! `proto/shm.md`, each test in its own iceoryx2 world. What starts other
//! processes (killed clients, the C header, Python) is in the system tests
//! (`tests/system/shm_*.rs`).

mod attitudes;
mod conformance;
mod fleet;
