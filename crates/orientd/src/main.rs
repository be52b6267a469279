//! The `orientd` binary: parse flags, bind, print the `listening on` line,
//! serve until SIGINT/SIGTERM, flush, exit 0 (1 on a runtime error, 2 on a
//! configuration error).

use clap::Parser;
use orientd::{App, RawConfig};
use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let raw = RawConfig::parse();
    let config = match raw.validate() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("orientd: configuration error: {e:#}");
            return ExitCode::from(2);
        }
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(&config.log));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr)
        .init();
    orientd::panic::install_hook();
    // Every connection and shared-memory service is a file: take the soft
    // open-file limit up to the hard one (as most servers do), and say so.
    match rlimit::increase_nofile_limit(u64::MAX) {
        Ok(n) => tracing::debug!(open_files = n, "open-file limit"),
        Err(e) => tracing::warn!(error = %e, "could not raise the open-file limit"),
    }
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("orientd: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match rt.block_on(run(config)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("orientd: {e:#}");
            ExitCode::FAILURE
        }
    }
}

async fn run(config: orientd::Config) -> anyhow::Result<()> {
    let listen = config.listen;
    let app = App::build(config)?;
    // The handlers are in place before the `listening on` line: a SIGTERM
    // sent as soon as it is read must be a graceful stop, not the default
    // action (death by signal).
    let shutdown = shutdown_signal()?;
    app.start_foxglove().await?;
    let listener = tokio::net::TcpListener::bind(listen)
        .await
        .map_err(|e| anyhow::anyhow!("cannot listen on {listen}: {e}"))?;
    let addr = listener.local_addr()?;
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "listening on http://{addr}")?;
        out.flush()?;
    }
    tracing::info!(%addr, "orientd serving");
    app.serve(listener, shutdown).await
}

/// Registers SIGINT and SIGTERM handlers now; the future completes on either.
#[cfg(unix)]
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut int = signal(SignalKind::interrupt())
        .map_err(|e| anyhow::anyhow!("cannot handle SIGINT: {e}"))?;
    let mut term = signal(SignalKind::terminate())
        .map_err(|e| anyhow::anyhow!("cannot handle SIGTERM: {e}"))?;
    Ok(async move {
        tokio::select! {
            _ = int.recv() => {},
            _ = term.recv() => {},
        }
    })
}

#[cfg(not(unix))]
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    Ok(async {
        let _ = tokio::signal::ctrl_c().await;
    })
}
