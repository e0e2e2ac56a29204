//! `sim`: run coop scenarios in simulated time.
//!
//! ```text
//! sim run config/scenarios/two-arm-carry.toml [--out DIR] [--no-record]
//! ```
//! Writes `metrics.json`, `run.mcap` and `report.png` to DIR (default `runs/NAME/`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "sim",
    about = "coop's simulator: run scenarios in simulated time"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in simulated time and write metrics, record and report.
    Run {
        /// Scenario file (config/scenarios/*.toml).
        scenario: PathBuf,
        /// Output folder (default runs/NAME).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Do not write run.mcap (faster).
        #[arg(long)]
        no_record: bool,
        /// Override the scenario's duration, s.
        #[arg(long)]
        duration: Option<f64>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            out,
            no_record,
            duration,
        } => match sim::cli::run_command(&scenario, out, !no_record, duration) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("sim: {e:#}");
                ExitCode::from(if e.downcast_ref::<sim::ScenarioError>().is_some() {
                    2
                } else {
                    1
                })
            }
        },
    }
}
