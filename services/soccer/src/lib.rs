//! `soccer` is the command line of the stack. `soccer run` launches every service as its
//! own OS process (each in its own process group, so Ctrl-C reaches the launcher alone),
//! supervises them (every child is reaped), evaluates vision against ground truth, stops
//! everything in order and writes the run's `summary.json`.
//!
//! It is the only part besides field-sim that opens the ground-truth service, and it does
//! so only to evaluate; it never sends anything to the robots.
//!
//! `soccer train` and `soccer experiment` run the trainer crate's own binary
//! ([`external`]): the launcher does not link the simulator.

pub mod attach;
pub mod estop;
pub mod evaluate;
pub mod external;
pub mod faults;
pub mod idle_poll;
pub mod iox2_config;
pub mod latency_report;
pub mod launch;
pub mod reap;
pub mod record;
pub mod relay;
pub mod replay;
pub mod summary;
pub mod supervisor;
pub mod systemd;
pub mod top;

/// Loads a subcommand's `--config`, with its `--prefix` applied. A config that does not load
/// is one line on stderr, and `Err` holds the exit code to return (2).
pub fn load_config(
    file: &std::path::Path,
    prefix: Option<&str>,
) -> Result<runtime::config::StackConfig, i32> {
    let mut config = runtime::config::StackConfig::load(file).map_err(|e| {
        log::error!("{e}");
        runtime::config::EXIT_BAD_CONFIG
    })?;
    if let Some(p) = prefix {
        config.stack.prefix = p.to_string();
    }
    Ok(config)
}
