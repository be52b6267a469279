//! The live progress bar of a run (stderr): accepted samples/s, requests/s
//! and totals, from the counters every sender task updates.

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use crate::config::{Config, ProgressMode};
use crate::run::Shared;

/// The live progress bar (stderr), when enabled; updated by a background
/// task every 250 ms until the bar is finished.
pub(crate) fn start(
    config: &Config,
    shared: Arc<Shared>,
    start: Instant,
) -> Option<indicatif::ProgressBar> {
    let on = match config.progress {
        ProgressMode::Always => true,
        ProgressMode::Never => false,
        ProgressMode::Auto => std::io::stderr().is_terminal(),
    };
    if !on {
        return None;
    }
    let by_time = config.stop.duration;
    let total_samples = config.stop.samples.map(|s| s * config.streams as u64);
    let len = match (by_time, total_samples) {
        (Some(d), _) => d.as_millis() as u64,
        (None, Some(s)) => s,
        (None, None) => 1,
    };
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(len),
        indicatif::ProgressDrawTarget::stderr(),
    );
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {percent:>3}% {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let b = bar.clone();
    tokio::spawn(async move {
        let mut last = (Instant::now(), 0u64, 0u64);
        loop {
            tokio::time::sleep(Duration::from_millis(250)).await;
            if b.is_finished() {
                break;
            }
            let now = Instant::now();
            let acc = shared.accepted.load(Ordering::Relaxed);
            let req = shared.requests.load(Ordering::Relaxed);
            let rej = shared.rejected.load(Ordering::Relaxed);
            let dt = (now - last.0).as_secs_f64().max(1e-9);
            b.set_message(format!(
                "{:>9.0} samples/s accepted, {:>7.0} req/s, {acc} accepted, {rej} rejected",
                (acc - last.1) as f64 / dt,
                (req - last.2) as f64 / dt,
            ));
            last = (now, acc, req);
            match by_time {
                Some(_) => b.set_position((now - start).as_millis() as u64),
                None => b.set_position(shared.sent.load(Ordering::Relaxed)),
            }
        }
    });
    Some(bar)
}
