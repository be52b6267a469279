//! WebSocket push: a [`Sink`] that keeps the latest attitude of every watched
//! stream in a `tokio::sync::watch` channel, and the per-client loop that sends
//! it at most `max_hz` times a second.
//!
//! Design: the engine calls [`Hub::on_update`] synchronously; that only
//! replaces the value in a watch channel (no await, no allocation beyond the
//! document), so a slow client can never slow ingest: it simply sees fewer,
//! newer documents (the channel coalesces).

use crate::convert::attitude_doc;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket};
use orient_engine::{AttitudeView, Sink, Update};
use orient_wire::json::AttitudeDoc;
use parking_lot::RwLock;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;

/// What a watcher sees.
#[derive(Debug, Clone)]
pub enum Event {
    /// The newest attitude document, with the engine's change number (0 for
    /// the document a channel starts with).
    Attitude(u64, Box<AttitudeDoc>),
    /// The stream was deleted.
    Removed,
}

/// The registry of watched streams.
#[derive(Default)]
pub struct Hub {
    channels: RwLock<HashMap<Arc<str>, watch::Sender<Event>>>,
}

impl Hub {
    /// Subscribes to `id`, seeding a new channel with `current()`. `current` runs
    /// under the hub's lock, so no update can slip between it and the
    /// subscription (the engine notifies sinks after releasing the stream).
    pub fn subscribe<E>(
        &self,
        id: &str,
        current: impl FnOnce() -> Result<AttitudeView, E>,
    ) -> Result<watch::Receiver<Event>, E> {
        let mut map = self.channels.write();
        // Drop channels nobody watches any more (bounded by watched streams).
        map.retain(|_, tx| tx.receiver_count() > 0);
        match map.get(id) {
            Some(tx) => Ok(tx.subscribe()),
            None => {
                let doc = attitude_doc(&current()?);
                let (tx, rx) = watch::channel(Event::Attitude(0, Box::new(doc)));
                map.insert(Arc::from(id), tx);
                Ok(rx)
            }
        }
    }
}

impl Sink for Hub {
    fn on_update(&self, u: &Update<'_>) {
        let map = self.channels.read();
        if let Some(tx) = map.get(u.id) {
            // Two writers of one stream may notify in the other order: keep
            // the newer change.
            tx.send_if_modified(|cur| {
                if matches!(cur, Event::Attitude(v, _) if *v > u.change) {
                    return false;
                }
                *cur = Event::Attitude(u.change, Box::new(attitude_doc(&u.view)));
                true
            });
        }
    }

    fn on_removed(&self, id: &str, _shm_key: u64) {
        if let Some(tx) = self.channels.write().remove(id) {
            tx.send_replace(Event::Removed);
        }
    }
}

/// The pause between two pushes to a client that asked for `max_hz`, or
/// `None` when it is so long (`max_hz` below about 3e-8, one a year) that
/// the client gets the current document on connect and no later one: a
/// period that long cannot be added to a clock without overflowing it, and
/// sending nothing more is within "at most `max_hz` per second".
#[must_use]
pub fn push_period(max_hz: f64) -> Option<Duration> {
    const LONGEST: Duration = Duration::from_secs(365 * 24 * 3600);
    Duration::try_from_secs_f64(1.0 / max_hz)
        .ok()
        .filter(|p| *p <= LONGEST)
}

/// Counts one connected client on the `orientd_ws_clients` gauge for as long
/// as it lives: the decrement is in `Drop`, so no early return, error or
/// panic in the client's task can skip it.
pub struct ClientCount(prometheus_client::metrics::gauge::Gauge);

impl ClientCount {
    /// Counts a client in.
    #[must_use]
    pub fn enter(gauge: prometheus_client::metrics::gauge::Gauge) -> Self {
        gauge.inc();
        Self(gauge)
    }
}

impl Drop for ClientCount {
    fn drop(&mut self) {
        self.0.dec();
    }
}

/// Serves one client: the current document at once, then every change, at
/// most once per `period` (`None`: none after the first), until the client
/// leaves, the stream is deleted, or the daemon shuts down. A deletion
/// closes the socket at once, also while the client is rate-limited.
pub async fn serve_client(
    mut socket: WebSocket,
    mut rx: watch::Receiver<Event>,
    period: Option<Duration>,
    mut shutdown: watch::Receiver<bool>,
    clients: prometheus_client::metrics::gauge::Gauge,
) {
    let _counted = ClientCount::enter(clients);
    let mut next = Some(tokio::time::Instant::now());
    let close = |reason: &'static str| {
        Message::Close(Some(CloseFrame {
            code: 1001,
            reason: Utf8Bytes::from_static(reason),
        }))
    };
    'outer: loop {
        let event = rx.borrow_and_update().clone();
        match event {
            Event::Removed => {
                let _ = socket.send(close("stream deleted")).await;
                break;
            }
            Event::Attitude(_, doc) => {
                let text = serde_json::to_string(&*doc).unwrap_or_default();
                if socket.send(Message::Text(text.into())).await.is_err() {
                    break;
                }
            }
        }
        // `None`: no push ever again (the period is beyond any clock).
        next = next.zip(period).and_then(|(n, p)| n.checked_add(p));
        // Rate limit, then wait for a change (one that came while limited
        // is sent when the limit ends); keep reading so pings and closes are
        // handled, and close at once on a deletion.
        let mut rate_limited = true;
        let mut pending = false;
        loop {
            tokio::select! {
                () = sleep_until_or_never(next), if rate_limited => {
                    rate_limited = false;
                    if pending {
                        break;
                    }
                }
                changed = rx.changed() => {
                    if changed.is_err() {
                        let _ = socket.send(close("stream deleted")).await;
                        break 'outer;
                    }
                    if matches!(*rx.borrow(), Event::Removed) || !rate_limited {
                        break;
                    }
                    pending = true;
                }
                msg = socket.recv() => match msg {
                    None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break 'outer,
                    Some(Ok(_)) => {}
                },
                _ = shutdown.changed() => {
                    let _ = socket.send(close("orientd shutting down")).await;
                    break 'outer;
                }
            }
        }
        let now = tokio::time::Instant::now();
        if let Some(n) = next
            && n < now
        {
            next = Some(now);
        }
    }
}

/// Sleeps until `at`, or forever for `None`.
async fn sleep_until_or_never(at: Option<tokio::time::Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prometheus_client::metrics::gauge::Gauge;

    /// Issue #14 item 2: a client task that panics still leaves the gauge.
    #[tokio::test]
    async fn ws_clients_gauge_survives_a_panicking_client_task() {
        let gauge = Gauge::default();
        let g = gauge.clone();
        let task = tokio::spawn(async move {
            let _counted = ClientCount::enter(g);
            tokio::task::yield_now().await;
            panic!("a bug in a client task");
        });
        assert!(task.await.unwrap_err().is_panic());
        assert_eq!(gauge.get(), 0);
        let counted = ClientCount::enter(gauge.clone());
        assert_eq!(gauge.get(), 1);
        drop(counted);
        assert_eq!(gauge.get(), 0);
    }

    /// Issue #14 item 1: periods for every `max_hz` in (0, 1000], none of
    /// which overflows a clock.
    #[test]
    fn push_period_for_tiny_and_huge_rates() {
        assert_eq!(push_period(1000.0), Some(Duration::from_millis(1)));
        assert_eq!(push_period(0.5), Some(Duration::from_secs(2)));
        for hz in [1e-300, 1e-19, 5e-324, 1e-9] {
            assert_eq!(push_period(hz), None, "{hz}");
        }
        let p = push_period(1e-7).unwrap();
        assert!(tokio::time::Instant::now().checked_add(p).is_some());
    }
}
