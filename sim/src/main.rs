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
    /// Run the simulated world as a process, serving the arms over Zenoh in real time.
    World {
        #[command(flatten)]
        cell: coop_link::CellArgs,
        /// Seconds to run (default: the scenario's duration plus 2 s).
        #[arg(long)]
        duration: Option<f64>,
        /// An arm that receives no torque for this many ms brakes.
        #[arg(long, default_value_t = 50.0)]
        brake_after: f64,
        #[command(flatten)]
        zenoh: coop_link::ZenohArgs,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::World {
            cell,
            duration,
            brake_after,
            zenoh,
        } => {
            let run = || -> anyhow::Result<()> {
                let s = sim::Scenario::load(&cell.scenario)?;
                let keys = cell.keys(&s.name)?;
                let options = sim::world_node::WorldOptions {
                    keys,
                    zenoh,
                    duration: duration.unwrap_or(s.duration + 2.0),
                    brake_after: std::time::Duration::from_secs_f64(brake_after * 1e-3),
                    verbose: true,
                };
                let summary = sim::world_node::run_world(&s, &options)?;
                println!(
                    "world: {} cycles ({} late), object travelled ≤ {:.1} mm, dropped ≤ {:.2} mm, grasp force ≤ {:.1} N, {} brake events",
                    summary.cycles,
                    summary.late_cycles,
                    summary.object_travel_max_m * 1e3,
                    summary.object_drop_max_m * 1e3,
                    summary.grasp_force_max_n,
                    summary.brake_events
                );
                Ok(())
            };
            match run() {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("sim world: {e:#}");
                    ExitCode::from(2)
                }
            }
        }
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
