//! `coop-fuzz`: fuzz one wire message (or all) for a number of payloads and print
//! what was accepted and refused per reason. Exit code 1 on a finding.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use coop_fuzz::{Harness, Target};

/// Fuzz coop's wire messages through their real receivers.
#[derive(Debug, Parser)]
struct Args {
    /// Message to fuzz (default: every one).
    #[arg(long, value_enum)]
    target: Option<Target>,
    /// Payloads per target.
    #[arg(long, default_value_t = 100_000)]
    runs: u64,
    /// Seed of the mutations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Scenario whose arms and controller receive the messages.
    #[arg(long, default_value = "config/scenarios/two-arm-carry.toml")]
    scenario: PathBuf,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let scenario = match coop_scenario::Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("coop-fuzz: {e:#}");
            return ExitCode::from(2);
        }
    };
    let targets = args.target.map_or(Target::ALL.to_vec(), |t| vec![t]);
    println!("| target | runs | accepted | refused (per reason) | runs/s |");
    println!("|---|---|---|---|---|");
    for t in targets {
        let started = std::time::Instant::now();
        let result = Harness::new(t, scenario.clone(), args.seed)
            .map_err(|e| e.to_string())
            .and_then(|mut h| h.run(args.runs).cloned().map_err(|f| f.to_string()));
        match result {
            Ok(r) => {
                let reasons: Vec<String> =
                    r.refused.iter().map(|(k, n)| format!("{k} {n}")).collect();
                println!(
                    "| {t:?} | {} | {} | {} | {:.0} |",
                    r.runs,
                    r.accepted,
                    reasons.join(", "),
                    r.runs as f64 / started.elapsed().as_secs_f64()
                );
            }
            Err(f) => {
                eprintln!("coop-fuzz: {t:?}: FINDING {f}");
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}
