//! `arm-agent --scenario FILE --arm ID [zenoh options] [fault options]`: one arm's
//! agent (`coop_nodes::agent`).

use clap::Parser;

#[derive(Parser)]
#[command(name = "arm-agent", about = "coop arm agent: one per arm")]
struct Cli {
    #[command(flatten)]
    args: coop_nodes::agent::AgentArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    coop_nodes::exit_with("arm-agent", coop_nodes::agent::run(cli.args).map(|_| ()))
}
