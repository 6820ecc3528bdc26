//! The command line every service binary takes. The launcher (`soccer run`) writes the
//! run's effective config into the output folder and starts each service with it.

use std::path::PathBuf;

/// The environment variable that may name the stack config, for every command that takes
/// `--config` (which wins over it), so that the relative default does not tie a tool to the
/// repository's root.
pub const CONFIG_ENV: &str = "SOCCER_CONFIG";

/// The config a command reads without `--config` or [`CONFIG_ENV`].
pub const DEFAULT_CONFIG: &str = "config/stack.toml";

/// Arguments common to every service.
#[derive(Debug, clap::Parser)]
#[command(version)]
pub struct ServiceArgs {
    /// The stack config (TOML).
    #[arg(long, env = CONFIG_ENV, default_value = DEFAULT_CONFIG)]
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
    parse_or_exit_as(T::command())
}

/// [`parse_or_exit`] with `command`, `T`'s own command as the caller named and described it
/// (each service binary has its own name and `--help` line over the shared [`ServiceArgs`]).
pub fn parse_or_exit_as<T: clap::FromArgMatches>(command: clap::Command) -> T {
    match command
        .try_get_matches()
        .and_then(|m| T::from_arg_matches(&m))
    {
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
