//! The frame of every service binary: parse the common arguments, load the config strictly
//! (exit 2 with one line naming file and key), install the shutdown signals, run the
//! service body, write `DIR/proc/<name>.json` and exit 0, or 1 with the error.

use std::path::PathBuf;

use clap::Parser;

use crate::args::ServiceArgs;
use crate::config::{StackConfig, EXIT_BAD_CONFIG};

/// Warm-up after which a service counts steady-state allocations: long enough for every
/// process of the stack to have started and connected its ports.
pub const WARM_UP_NS: u64 = 3_000_000_000;

/// What a service body gets.
pub struct Context {
    /// The validated config.
    pub config: StackConfig,
    /// The run's output folder.
    pub out: PathBuf,
    /// `--robot`, for per-robot services.
    pub robot: Option<u8>,
    /// This process's name (`srp-tx-3` for robot 3's transmitter).
    pub name: String,
}

/// Runs a service: `body` returns the service's own report fields (a JSON object) or an
/// error. Never returns.
pub fn main(
    base_name: &str,
    body: impl FnOnce(&Context) -> Result<serde_json::Value, Box<dyn std::error::Error>>,
) -> ! {
    let args = match ServiceArgs::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            std::process::exit(if e.use_stderr() { EXIT_BAD_CONFIG } else { 0 });
        }
    };
    let config = match StackConfig::load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(EXIT_BAD_CONFIG);
        }
    };
    let name = match args.robot {
        Some(id) => format!("{base_name}-{id}"),
        None => base_name.to_string(),
    };
    crate::signals::install();
    let ctx = Context {
        config,
        out: args.out,
        robot: args.robot,
        name,
    };
    let result = body(&ctx);
    crate::alloc::end_steady();
    let (code, mut report) = match result {
        Ok(v) => (0, v),
        Err(e) => {
            eprintln!("error: {}: {e}", ctx.name);
            (1, serde_json::json!({ "error": e.to_string() }))
        }
    };
    if let Some(obj) = report.as_object_mut() {
        obj.insert("name".into(), ctx.name.clone().into());
        obj.insert("pid".into(), std::process::id().into());
        obj.insert("exit_code".into(), code.into());
        let steady = crate::alloc::steady_allocs();
        let loans = crate::alloc::steady_loans();
        obj.insert("steady_allocs".into(), steady.into());
        obj.insert("steady_ipc_loans".into(), loans.into());
        obj.insert(
            "steady_allocs_own".into(),
            steady.saturating_sub(loans).into(),
        );
        obj.insert("total_allocs".into(), crate::alloc::total_allocs().into());
        obj.insert("steady_marked".into(), crate::alloc::is_steady().into());
    }
    if let Err(e) = crate::report::write_process_report(&ctx.out, &ctx.name, &report) {
        eprintln!("error: {}: cannot write its report: {e}", ctx.name);
    }
    std::process::exit(code)
}

/// Marks the end of warm-up once `WARM_UP_NS` have passed since `started_ns`. Cheap enough to
/// call every iteration.
pub fn mark_steady_after_warm_up(started_ns: u64, now_ns: u64) {
    if !crate::alloc::is_steady() && now_ns.saturating_sub(started_ns) >= WARM_UP_NS {
        crate::alloc::mark_steady();
    }
}
