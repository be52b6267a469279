//! Wiring: the shared state of one daemon instance, building it from a
//! [`Config`], and serving it on a listener until shutdown.

use crate::config::Config;
use crate::metrics::Metrics;
use crate::persist::Persistence;
use crate::ws::Hub;
use orient_engine::{Engine, EngineConfig, Sink};
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use tokio::net::TcpListener;
use tokio::sync::watch;

/// Everything a request handler may touch.
pub struct AppState {
    /// The validated configuration.
    pub config: Config,
    /// The streams.
    pub engine: Arc<Engine>,
    /// Metrics registry.
    pub metrics: Arc<Metrics>,
    /// WebSocket fan-out.
    pub hub: Arc<Hub>,
    /// Durability driver.
    pub persist: Persistence,
    /// False once shutdown has begun (`/readyz` answers 503).
    ready: AtomicBool,
    /// Flips to true at shutdown; long-lived tasks (WebSockets) watch it.
    shutdown: watch::Sender<bool>,
}

impl AppState {
    /// Whether the daemon accepts work.
    pub fn is_ready(&self) -> bool {
        self.ready.load(Ordering::Acquire)
    }

    /// A receiver that changes when shutdown begins.
    pub fn shutdown_signal(&self) -> watch::Receiver<bool> {
        self.shutdown.subscribe()
    }

    /// Begins shutdown: not ready, WebSockets close.
    pub fn begin_shutdown(&self) {
        self.ready.store(false, Ordering::Release);
        self.shutdown.send_replace(true);
    }
}

/// A built daemon: state loaded, ready to serve.
pub struct App {
    state: Arc<AppState>,
}

impl App {
    /// Builds the engine, loads persisted state (per `config.durability`) and
    /// starts background persistence.
    pub fn build(config: Config) -> anyhow::Result<Self> {
        let metrics = Arc::new(Metrics::new());
        let hub = Arc::new(Hub::default());
        let sinks: Vec<Arc<dyn Sink>> = vec![hub.clone()];
        let engine = Arc::new(Engine::new(
            EngineConfig {
                max_streams: config.max_streams,
                ..EngineConfig::default()
            },
            sinks,
        ));
        let persist = Persistence::open(&config, engine.clone(), metrics.clone())?;
        metrics.streams.set(engine.len() as i64);
        let (shutdown, _) = watch::channel(false);
        Ok(Self {
            state: Arc::new(AppState {
                config,
                engine,
                metrics,
                hub,
                persist,
                ready: AtomicBool::new(true),
                shutdown,
            }),
        })
    }

    /// The shared state (tests drive the router with it).
    #[must_use]
    pub fn state(&self) -> Arc<AppState> {
        self.state.clone()
    }

    /// The router over this app's state.
    #[must_use]
    pub fn router(&self) -> axum::Router {
        crate::http::router(self.state.clone())
    }

    /// Serves on `listener` until `shutdown` completes, then stops accepting,
    /// finishes in-flight requests, closes WebSockets and flushes state.
    pub async fn serve(
        self,
        listener: TcpListener,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> anyhow::Result<()> {
        let state = self.state.clone();
        let router = self.router();
        let st = state.clone();
        axum::serve(listener, router)
            .with_graceful_shutdown(async move {
                shutdown.await;
                tracing::info!("shutdown requested: finishing in-flight requests");
                st.begin_shutdown();
            })
            .await?;
        state.persist.shutdown()?;
        tracing::info!("state flushed; bye");
        Ok(())
    }
}
