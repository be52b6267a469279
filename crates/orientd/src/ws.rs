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
                if matches!(cur, Event::Attitude(v, _) if *v > u.version) {
                    return false;
                }
                *cur = Event::Attitude(u.version, Box::new(attitude_doc(&u.view())));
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

/// Serves one client: the current document at once, then every change, at
/// most once per `period`, until the client leaves, the stream is deleted, or
/// the daemon shuts down.
pub async fn serve_client(
    mut socket: WebSocket,
    mut rx: watch::Receiver<Event>,
    period: Duration,
    mut shutdown: watch::Receiver<bool>,
    clients: prometheus_client::metrics::gauge::Gauge,
) {
    clients.inc();
    let mut next = tokio::time::Instant::now();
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
        next += period;
        // Rate limit, then wait for a change; keep reading so pings and
        // closes are handled.
        let mut rate_limited = true;
        loop {
            tokio::select! {
                () = tokio::time::sleep_until(next), if rate_limited => rate_limited = false,
                changed = rx.changed(), if !rate_limited => {
                    if changed.is_err() {
                        let _ = socket.send(close("stream deleted")).await;
                        break 'outer;
                    }
                    break;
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
        if next < now {
            next = now;
        }
    }
    clients.dec();
}
