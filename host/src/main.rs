//! The `drcc` command-line tool: `eval`, `merge`, `demo`, `sweep`, `risk`, `fit-forecaster`,
//! `forecast-eval`, `export-forecasts`. The commands live in [`drcc_host::cli`]; this binary
//! parses the command line, runs one and turns its error into `drcc: error: …` and exit code 1.

use std::process::ExitCode;

use clap::Parser;
use drcc_host::cli::args::Cli;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match drcc_host::cli::commands::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("drcc: error: {e}");
            ExitCode::FAILURE
        }
    }
}
