//! The command line every service binary takes. The launcher (`soccer run`) writes the
//! run's effective config into the output folder and starts each service with it.

use std::path::PathBuf;

/// Arguments common to every service.
#[derive(Debug, clap::Parser)]
pub struct ServiceArgs {
    /// The stack config (TOML).
    #[arg(long, default_value = "config/stack.toml")]
    pub config: PathBuf,
    /// The run's output folder: the process writes `proc/<name>.json` here at exit.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Robot id (srp-tx only).
    #[arg(long)]
    pub robot: Option<u8>,
}

/// Parses the command line into `T`. On `--help` or `--version` prints it and exits 0; on a
/// bad argument prints clap's message and usage and exits 2, as every binary of the stack
/// does (`runtime::config::EXIT_BAD_CONFIG`).
pub fn parse_or_exit<T: clap::Parser>() -> T {
    match T::try_parse() {
        Ok(t) => t,
        Err(e) => {
            let _ = e.print();
            std::process::exit(if e.use_stderr() {
                crate::config::EXIT_BAD_CONFIG
            } else {
                0
            });
        }
    }
}
