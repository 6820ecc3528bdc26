//! `soccer`: run the stack.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "soccer",
    version,
    about = "A zero-copy real-time control stack for a team of wheeled soccer robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Start every service as its own process, supervise them, and write DIR/summary.json.
    Run {
        /// The stack config.
        #[arg(long, default_value = "config/stack.toml")]
        config: PathBuf,
        /// Stop after this many seconds (default: run until Ctrl-C).
        #[arg(long)]
        duration: Option<f64>,
        /// The opposing team: still | basic (overrides match.opponent).
        #[arg(long)]
        opponent: Option<String>,
        /// The report folder (default: out/run-<unix time>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The stack prefix (overrides stack.prefix); two stacks need two prefixes.
        #[arg(long)]
        prefix: Option<String>,
    },
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            std::process::exit(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let code = match cli.command {
        Command::Run {
            config,
            duration,
            opponent,
            out,
            prefix,
        } => soccer::launch::run_command(soccer::launch::RunArgs {
            config,
            duration_s: duration,
            opponent,
            out,
            prefix,
        }),
    };
    std::process::exit(code)
}
