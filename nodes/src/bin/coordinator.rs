//! `coordinator --scenario FILE [zenoh options] [fault options]`: the cell's
//! coordinator (`coop_nodes::coordinator`).

use clap::Parser;

#[derive(Parser)]
#[command(name = "coordinator", about = "coop coordinator: one per cell")]
struct Cli {
    #[command(flatten)]
    args: coop_nodes::coordinator::CoordinatorArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    coop_nodes::exit_with(
        "coordinator",
        coop_nodes::coordinator::run(cli.args).map(|_| ()),
    )
}
