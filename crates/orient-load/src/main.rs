//! The `orient-load` binary: parse flags, run the load test on a Tokio runtime,
//! print the summary table, and map the outcome to an exit code (see `--help`).

use std::process::ExitCode;

use clap::Parser;
use orient_load::{Args, LoadError};

fn main() -> ExitCode {
    let args = Args::parse();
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
