//! The `orient-load` binary: parse flags, run the load test on a Tokio runtime,
//! print the summary table, and map the outcome to an exit code (see `--help`).

use std::process::ExitCode;

use clap::Parser;
use orient_load::{Args, LoadError};

fn main() -> ExitCode {
    let mut args = Args::parse();
    if let Some(orient_load::config::Command::Replay(r)) = args.command.take() {
        return match orient_load::replay::run(&r) {
            Ok(report) => {
                print!("{}", report.table());
                ExitCode::from(u8::from(!report.passed))
            }
            Err(e) => {
                eprintln!("orient-load replay: {e}");
                ExitCode::from(e.exit_code())
            }
        };
    }
    let config = match args.validate() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("orient-load: {e}");
            return ExitCode::from(LoadError::from(e).exit_code());
        }
    };
    let mut rt = tokio::runtime::Builder::new_multi_thread();
    rt.enable_all();
    if config.threads > 0 {
        rt.worker_threads(config.threads);
    }
    let rt = match rt.build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("orient-load: cannot start the async runtime: {e}");
            return ExitCode::from(7);
        }
    };
    match rt.block_on(orient_load::run(config)) {
        Ok(report) => {
            print!("{}", report.table());
            ExitCode::from(orient_load::exit_code(&report))
        }
        Err(e) => {
            eprintln!("orient-load: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
