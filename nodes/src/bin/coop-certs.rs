//! `coop-certs --scenario FILE --out DIR [--operator NAME]… [--host NAME]…`: makes a
//! cell's certificate authority, one certificate per process role (`coordinator`,
//! `world`, `arm-<i>`, each operator) and each role's Zenoh configuration
//! (`DIR/<role>.json5`: mutual TLS with its certificate and the cell's access control
//! list; `coop_link::secure`). Give each process its own file with `--zenoh-config`
//! and `tls/HOST:PORT` endpoints; keep `DIR/ca.key` off the cell's machines.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "coop-certs",
    about = "coop: certificates and Zenoh configs (mutual TLS + access control) for one cell"
)]
struct Cli {
    #[command(flatten)]
    cell: coop_link::CellArgs,
    /// Folder to write into (created).
    #[arg(long)]
    out: std::path::PathBuf,
    /// An operator allowed to publish the emergency stop (repeatable; default:
    /// `operator`).
    #[arg(long = "operator", value_name = "NAME")]
    operators: Vec<String>,
    /// A host name or address the processes are reached at (repeatable; the
    /// certificates always name `localhost` and 127.0.0.1).
    #[arg(long = "host", value_name = "NAME")]
    hosts: Vec<String>,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let scenario = coop_scenario::Scenario::load(&cli.cell.scenario)?;
    let keys = cli.cell.keys(&scenario.name)?;
    let operators = if cli.operators.is_empty() {
        vec!["operator".to_string()]
    } else {
        cli.operators
    };
    let cell = coop_link::secure::Cell {
        prefix: cli.cell.prefix.clone(),
        cell: cli.cell.cell.clone().unwrap_or(scenario.name.clone()),
        arms: scenario.arms.len() as u16,
        operators,
    };
    let configs = cell.generate(&cli.out, &cli.hosts)?;
    println!(
        "coop-certs: cell {} ({} arms): authority {}",
        keys.status().trim_end_matches("/coordinator/status"),
        cell.arms,
        cli.out.join("ca.pem").display()
    );
    for (role, path) in configs {
        println!("  {role:<12} --zenoh-config {}", path.display());
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    coop_nodes::exit_with("coop-certs", run(Cli::parse()))
}
