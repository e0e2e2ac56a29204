//! `sim`: run coop scenarios in simulated time.
//!
//! ```text
//! sim run config/scenarios/two-arm-carry.toml [--out DIR] [--no-record]
//! ```
//! Writes `metrics.json`, `run.mcap` and `report.png` to DIR (default `runs/NAME/`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use sim::Scenario;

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
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            out,
            no_record,
        } => match sim::cli::run_command(&scenario, out, !no_record) {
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

#[allow(dead_code)]
fn _types(_: Scenario) {}
