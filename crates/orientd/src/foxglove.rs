//! The Foxglove live data source (`--foxglove ADDR`): the official Foxglove
//! SDK's WebSocket server, with two channels per stream (see [`crate::live`])
//! kept in step with the streams, fed by a [`Sink`] that never slows ingest.
//!
//! Design: the engine's calls ([`Sink::on_update`], created, removed) only
//! put the stream's id into a set of touched streams (a short lock; an
//! allocation once per stream and tick). A publisher task wakes once per
//! period, takes the set, reads each touched stream's current attitude from
//! the engine, and logs it on its channels — so each channel carries at most
//! one message per period, a stalled client loses intermediate attitudes (the
//! SDK drops its oldest queued messages), and a stream the engine no longer
//! has loses its channels. A client that subscribes gets the channel's latest
//! attitude at once (the SDK's listener hook, logged to that client only).

use crate::live;
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelId, Context, RawChannel, WebSocketServerHandle};
use orient_engine::{AttitudeView, Engine, Sink, Update};
use parking_lot::Mutex;
use std::collections::{HashMap, HashSet};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

/// The validated `--foxglove` settings.
#[derive(Debug, Clone)]
pub struct FoxgloveConfig {
    /// Where the WebSocket server listens.
    pub addr: SocketAddr,
    /// Each channel carries at most one message per period.
    pub period: Duration,
}

/// Which of a stream's two channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Transform,
    Attitude,
}

/// One stream's channels and the attitude they last carried.
struct StreamChannels {
    transform: Arc<RawChannel>,
    attitude: Arc<RawChannel>,
    last: AttitudeView,
}

/// The channels, shared by the publisher task and the SDK's listener.
#[derive(Default)]
struct Channels {
    by_stream: HashMap<Arc<str>, StreamChannels>,
    by_channel: HashMap<ChannelId, (Arc<str>, Kind)>,
}

impl Channels {
    /// The message `kind` of `id`'s latest attitude, and its channel.
    fn latest(&self, channel: ChannelId) -> Option<(Arc<RawChannel>, Vec<u8>)> {
        let (id, kind) = self.by_channel.get(&channel)?;
        let s = self.by_stream.get(id)?;
        Some(match kind {
            Kind::Transform => (s.transform.clone(), live::transform_message(id, &s.last)),
            Kind::Attitude => (s.attitude.clone(), live::attitude_message(&s.last)),
        })
    }
}

/// The Foxglove sink and server. Build with [`Foxglove::new`], register as an
/// engine sink, then [`Foxglove::start`].
pub struct Foxglove {
    config: FoxgloveConfig,
    /// Streams changed since the publisher's last tick.
    touched: Mutex<HashSet<Arc<str>>>,
    channels: Arc<Mutex<Channels>>,
    context: Arc<Context>,
    running: Mutex<Option<Running>>,
}

struct Running {
    server: WebSocketServerHandle,
    publisher: tokio::task::JoinHandle<()>,
    stop: tokio::sync::watch::Sender<bool>,
}

/// Sends a new subscriber the channel's latest attitude.
struct Listener(Arc<Mutex<Channels>>);

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let latest = self.0.lock().latest(channel.id());
        if let Some((ch, msg)) = latest {
            ch.log_to_sink(&msg, client.sink_id());
        }
    }
}

impl Foxglove {
    /// A sink that collects changes until started.
    #[must_use]
    pub fn new(config: FoxgloveConfig) -> Arc<Self> {
        Arc::new(Self {
            config,
            touched: Mutex::new(HashSet::new()),
            channels: Arc::new(Mutex::new(Channels::default())),
            context: Context::new(),
            running: Mutex::new(None),
        })
    }

    /// Binds the server and starts the publisher (on the current tokio
    /// runtime); every stream the engine holds gets its channels. Returns
    /// the address bound.
    pub async fn start(self: &Arc<Self>, engine: Arc<Engine>) -> anyhow::Result<SocketAddr> {
        let addr = self.config.addr;
        let server = self
            .context
            .websocket_server()
            .name(concat!("orientd ", env!("CARGO_PKG_VERSION")))
            .bind(addr.ip().to_string(), addr.port())
            .listener(Arc::new(Listener(self.channels.clone())))
            .start()
            .await
            .map_err(|e| anyhow::anyhow!("cannot serve Foxglove on {addr}: {e}"))?;
        let bound = SocketAddr::new(addr.ip(), server.port());
        {
            let mut t = self.touched.lock();
            for v in engine.list() {
                t.insert(v.id.clone());
            }
        }
        let (stop, stopped) = tokio::sync::watch::channel(false);
        let me = self.clone();
        let publisher = tokio::spawn(async move { me.publish(engine, stopped).await });
        *self.running.lock() = Some(Running {
            server,
            publisher,
            stop,
        });
        tracing::info!(%bound, "Foxglove server listening (ws://{bound})");
        Ok(bound)
    }

    /// Stops the publisher and the server (clients are disconnected).
    pub async fn shutdown(&self) {
        let running = self.running.lock().take();
        if let Some(r) = running {
            r.stop.send_replace(true);
            let _ = r.publisher.await;
            r.server.stop().wait().await;
        }
    }

    async fn publish(&self, engine: Arc<Engine>, mut stopped: tokio::sync::watch::Receiver<bool>) {
        let mut tick = tokio::time::interval(self.config.period);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = stopped.changed() => return,
            }
            let touched = std::mem::take(&mut *self.touched.lock());
            for id in touched {
                match engine.attitude(&id) {
                    Ok(view) => self.publish_one(&id, &view),
                    Err(_) => self.remove(&id),
                }
            }
        }
    }

    /// Logs `view` on `id`'s channels, advertising them first if new.
    fn publish_one(&self, id: &Arc<str>, view: &AttitudeView) {
        let mut ch = self.channels.lock();
        if !ch.by_stream.contains_key(id) {
            let Some(s) = self.open(id, view) else {
                return;
            };
            ch.by_channel
                .insert(s.transform.id(), (id.clone(), Kind::Transform));
            ch.by_channel
                .insert(s.attitude.id(), (id.clone(), Kind::Attitude));
            ch.by_stream.insert(id.clone(), s);
        }
        let Some(s) = ch.by_stream.get_mut(id) else {
            return;
        };
        s.last = *view;
        let (transform, attitude) = (s.transform.clone(), s.attitude.clone());
        drop(ch);
        // Encode only for channels somebody listens to.
        if transform.has_sinks() {
            transform.log(&live::transform_message(id, view));
        }
        if attitude.has_sinks() {
            attitude.log(&live::attitude_message(view));
        }
    }

    fn open(&self, id: &str, view: &AttitudeView) -> Option<StreamChannels> {
        let build = |topic: String, encoding: &str, schema: foxglove::Schema| {
            self.context
                .channel_builder(topic)
                .message_encoding(encoding)
                .schema(schema)
                .build_raw()
                .map_err(|e| tracing::warn!(stream = id, error = %e, "Foxglove channel not opened"))
                .ok()
        };
        let transform = build(
            live::transform_topic(id),
            "protobuf",
            live::transform_schema(),
        )?;
        let Some(attitude) = build(live::attitude_topic(id), "json", live::attitude_schema())
        else {
            transform.close();
            return None;
        };
        Some(StreamChannels {
            transform,
            attitude,
            last: *view,
        })
    }

    /// Closes (unadvertises) `id`'s channels.
    fn remove(&self, id: &str) {
        let mut ch = self.channels.lock();
        if let Some(s) = ch.by_stream.remove(id) {
            ch.by_channel.remove(&s.transform.id());
            ch.by_channel.remove(&s.attitude.id());
            drop(ch);
            s.transform.close();
            s.attitude.close();
        }
    }

    fn touch(&self, id: &str) {
        let mut t = self.touched.lock();
        if !t.contains(id) {
            t.insert(Arc::from(id));
        }
    }
}

impl Sink for Foxglove {
    fn on_update(&self, u: &Update<'_>) {
        self.touch(u.id);
    }
    fn on_created(&self, id: &str, _shm_key: u64) {
        self.touch(id);
    }
    fn on_removed(&self, id: &str, _shm_key: u64) {
        self.touch(id);
    }
}
