//! System tests: each module starts the real binaries (built from this
//! checkout by `support::bin`) or other processes, binds `127.0.0.1:0`, and
//! gives every test its own data dir and shared-memory prefix, so the tests
//! run in parallel and leave nothing behind.

mod support;

mod daemon;
mod dashboard;
mod deploy_artifacts;
mod deploy_k8s;
mod deploy_nginx;
mod disk_faults;
mod estimation;
mod foxglove;
mod http_parser;
mod load_cli;
mod load_harness;
mod pyenv;
mod record;
mod replay;
mod schemathesis;
mod shm_crash;
mod shm_daemon;
mod shm_layout;
mod shm_python;
mod shm_shutdown;
mod shm_systemd;
mod smoke;
mod startup;
mod store_crash;
