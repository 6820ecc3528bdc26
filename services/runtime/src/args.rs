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
