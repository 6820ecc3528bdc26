//! Finding the running stack of a prefix, for the tools that attach to it (`soccer top`,
//! `soccer estop`): the prefix's home ([`runtime::prefix`]) names the launcher (its lock)
//! and the run's report folder (`run-dir`), whose `stack.toml` is the effective config the
//! services run on.

use std::fs;
use std::path::{Path, PathBuf};

use runtime::config::StackConfig;

/// A running stack.
#[derive(Debug, Clone)]
pub struct Running {
    /// Its prefix.
    pub prefix: String,
    /// The launcher's pid.
    pub launcher: u32,
    /// The run's report folder.
    pub dir: PathBuf,
    /// The run's effective config (`DIR/stack.toml`), else the one given.
    pub config: StackConfig,
}

/// Finds the running stack of `config`'s prefix (its report folder: `dir`, or the one the
/// prefix names), or says why there is none.
pub fn locate(config: &StackConfig, dir: Option<&Path>) -> Result<Running, String> {
    let prefix = config.stack.prefix.clone();
    let home = runtime::prefix::home(&prefix);
    let not_running = |why: String| format!("no stack {prefix:?} is running: {why}");
    let Some(launcher) = runtime::prefix::launcher_pid(&prefix) else {
        return Err(not_running(format!(
            "no live launcher holds {} (start one with `soccer run`)",
            home.join(runtime::prefix::LOCK_FILE).display()
        )));
    };
    let dir = match dir {
        Some(d) => d.to_path_buf(),
        None => runtime::prefix::run_dir_of(&prefix).ok_or_else(|| {
            not_running(format!(
                "{} does not exist",
                home.join(runtime::prefix::RUN_DIR_FILE).display()
            ))
        })?,
    };
    // The services run on the effective config the launcher wrote; fall back on the one
    // given (the loop periods and robot ids come from it).
    let config = StackConfig::load(&dir.join("stack.toml")).unwrap_or_else(|_| config.clone());
    Ok(Running {
        prefix,
        launcher,
        dir,
        config,
    })
}

/// How many services wrote `DIR/proc/<name>.ready` (the launcher's `stack.ready` aside).
pub fn ready_processes(dir: &Path) -> usize {
    let Ok(entries) = fs::read_dir(dir.join("proc")) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| {
            let p = e.path();
            p.extension().is_some_and(|x| x == "ready")
                && e.file_name() != runtime::service::STACK_READY
        })
        .count()
}
