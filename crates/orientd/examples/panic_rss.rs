//! Measures what one panic costs in resident memory that stays, with the
//! standard panic hook or orientd's (`orientd::panic::install_hook`), for
//! `BENCHMARKS.md`. Run with `RUST_BACKTRACE=1` (what made the standard hook
//! symbolise a backtrace and keep the debug info it loaded):
//! `RUST_BACKTRACE=1 cargo run --release -p orientd --example panic_rss -- std|orientd`.

fn rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

fn main() {
    let hook = std::env::args().nth(1).unwrap_or_else(|| "orientd".into());
    if hook == "orientd" {
        orientd::panic::install_hook();
    }
    let before = rss_kib();
    let mut after_first = 0;
    for i in 0..100 {
        let r = std::panic::catch_unwind(|| {
            if std::hint::black_box(true) {
                panic!("measured panic {i}");
            }
        });
        assert!(r.is_err());
        if i == 0 {
            after_first = rss_kib();
        }
    }
    let after = rss_kib();
    println!(
        "hook={hook} RUST_BACKTRACE={:?}: RSS {before} KiB before, +{} KiB after the first panic, +{} KiB after 100",
        std::env::var("RUST_BACKTRACE").ok(),
        after_first.saturating_sub(before),
        after.saturating_sub(before)
    );
}
