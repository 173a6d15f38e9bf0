//! The `crater` command line. Each command lives in its own module under `cli/`; this file
//! parses the arguments, dispatches, and turns errors into exit codes.

mod cli;

use std::process::ExitCode;

use clap::Parser;
use crater::Error;

fn main() -> ExitCode {
    cli::common::ensure_runtime_dir();
    let cli = cli::Cli::parse();
    match cli::dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = match e.downcast_ref::<Error>() {
                Some(Error::Scene(_) | Error::Input(_)) => 2,
                // As a shell reports a process its signal ended: 128 + the signal.
                Some(Error::Interrupted { signal }) => 128 + (*signal as u8),
                _ => 1,
            };
            eprintln!("error: {e:#}");
            ExitCode::from(code)
        }
    }
}
