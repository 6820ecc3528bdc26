//! The frame of every service binary: owner-only file creation (`umask 077`), parse the
//! common arguments, install the logger (`SOCCER_LOG`, `IOX2_LOG_LEVEL`: a bad level exits 2,
//! [`crate::logger`]), load the config strictly (exit 2 with one line naming file and key),
//! refuse insecure stack folders (exit 2, [`crate::security::check_stack_dirs`]), install
//! the shutdown signals, run the service body, write `DIR/proc/<name>.json` and exit 0, or
//! 1 with the error.

use std::path::PathBuf;

use crate::args::ServiceArgs;
use crate::config::{StackConfig, EXIT_BAD_CONFIG};

/// Least warm-up after which a service counts steady-state allocations (see [`WarmUp`]).
pub const WARM_UP_NS: u64 = 3_000_000_000;

/// What a service body gets.
pub struct Context {
    /// The validated config.
    pub config: StackConfig,
    /// The file it was read from (`--config`).
    pub config_file: PathBuf,
    /// The run's output folder.
    pub out: PathBuf,
    /// `--robot`, for per-robot services.
    pub robot: Option<u8>,
    /// This process's name (`srp-tx-3` for robot 3's transmitter).
    pub name: String,
}

/// A service body's error meaning "this cannot run as configured" (a policy file that cannot
/// be used): like a bad config, one line and exit code 2, no exit report.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadConfig(pub String);

/// Runs a service named `base_name` (its `--help` line is `about`, the crate's description):
/// `body` returns the service's own report fields (a struct of
/// `shared_types::reports`) or an error. Never returns.
pub fn main<R: serde::Serialize>(
    base_name: &'static str,
    about: &'static str,
    body: impl FnOnce(&Context) -> Result<R, Box<dyn std::error::Error>>,
) -> ! {
    main_with_args(base_name, about, |ctx: &Context, NoArgs {}| body(ctx))
}

/// No arguments beyond [`ServiceArgs`].
#[derive(Debug, clap::Args)]
pub struct NoArgs {}

/// [`ServiceArgs`] and a service's own arguments `A`, parsed from one command line.
struct WithArgs<A> {
    common: ServiceArgs,
    extra: A,
}

impl<A: clap::FromArgMatches> clap::FromArgMatches for WithArgs<A> {
    fn from_arg_matches(m: &clap::ArgMatches) -> Result<Self, clap::Error> {
        Ok(WithArgs {
            common: ServiceArgs::from_arg_matches(m)?,
            extra: A::from_arg_matches(m)?,
        })
    }
    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> Result<(), clap::Error> {
        self.common.update_from_arg_matches(m)?;
        self.extra.update_from_arg_matches(m)
    }
}

/// [`main`] for a service with arguments of its own (`A`, beside [`ServiceArgs`]): `body`
/// gets them too.
pub fn main_with_args<A: clap::Args, R: serde::Serialize>(
    base_name: &'static str,
    about: &'static str,
    body: impl FnOnce(&Context, A) -> Result<R, Box<dyn std::error::Error>>,
) -> ! {
    // Before anything is created: every file of the stack is owner-only.
    crate::security::set_private_umask();
    // The name and `--help` line last: `A`'s own doc comment would replace them.
    let command = A::augment_args(<ServiceArgs as clap::CommandFactory>::command())
        .name(base_name)
        .bin_name(base_name)
        .about(about);
    let WithArgs {
        common: args,
        extra,
    } = crate::args::parse_or_exit_as(command);
    let name = match args.robot {
        Some(id) => format!("{base_name}-{id}"),
        None => base_name.to_string(),
    };
    // Before anything logs or touches iceoryx2; a bad level exits 2.
    crate::logger::init_or_exit(&name);
    let config = match StackConfig::load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            log::error!("{e}");
            std::process::exit(EXIT_BAD_CONFIG);
        }
    };
    if let Err(e) = crate::security::check_stack_dirs(&config) {
        log::error!("{e}");
        std::process::exit(EXIT_BAD_CONFIG);
    }
    let levels = crate::logger::levels();
    log::debug!(
        "pid {}, config {}, out {}, prefix {:?}, {}={}, {}={}",
        std::process::id(),
        args.config.display(),
        args.out.display(),
        config.stack.prefix,
        crate::logger::LEVEL_ENV,
        crate::logger::level_name(levels.soccer),
        crate::logger::IOX2_LEVEL_ENV,
        crate::logger::iox2_level_name(levels.iceoryx2),
    );
    crate::signals::install();
    let ctx = Context {
        config,
        config_file: args.config.clone(),
        out: args.out,
        robot: args.robot,
        name,
    };
    // Room for the exit report, should the disk fill during the run.
    let reserve_path = crate::report::process_reserve_path(&ctx.out, &ctx.name);
    let mut reserve = reserve_path
        .parent()
        .map_or(Ok(()), crate::report::create_private_dir)
        .and_then(|()| {
            crate::report::Reserve::new(reserve_path.clone(), crate::report::PROCESS_REPORT_RESERVE)
        })
        .map_err(|e| log::warn!("no room held for its report: {e}"))
        .ok();
    let result = body(&ctx, extra);
    crate::alloc::end_steady();
    let (code, body, error) = match result {
        Ok(v) => (0, Some(v), None),
        Err(e) if e.is::<BadConfig>() => {
            log::error!("{e}");
            std::process::exit(EXIT_BAD_CONFIG);
        }
        Err(e) => {
            log::error!("{e}");
            (1, None, Some(e.to_string()))
        }
    };
    let report = shared_types::reports::ExitReport {
        body,
        error,
        name: ctx.name.clone(),
        pid: std::process::id(),
        exit_code: code,
        steady_allocs: crate::alloc::steady_allocs(),
        total_allocs: crate::alloc::total_allocs(),
        steady_marked: crate::alloc::is_steady(),
        exempt_threads: crate::alloc::exempt_threads()
            .into_iter()
            .map(String::from)
            .collect(),
    };
    if let Err(e) =
        crate::report::write_process_report(&ctx.out, &ctx.name, &report, reserve.as_mut())
    {
        log::error!("cannot write its report: {e}");
    }
    drop(reserve);
    if crate::logger::dropped() > 0 {
        // Written if stderr works again; the count is what a reader of a full log misses.
        log::warn!(
            "{} log lines could not be written",
            crate::logger::dropped()
        );
    }
    log::info!("exits with code {code}");
    std::process::exit(code)
}

/// Decides when a service's steady state starts: [`WARM_UP_NS`] after its loop started
/// and one second after the whole stack is assembled. A process joining or leaving makes
/// every iceoryx2 notifier of its services rebuild its listener list (one heap allocation),
/// so steady state means "nobody is still joining".
///
/// On its first tick a service writes `DIR/proc/<name>.ready` (its ports exist by then); the
/// launcher writes `DIR/proc/stack.ready` once every service has. Until steady state the
/// service looks for that file at most every 100 ms (a `stat`, never after warm-up). A
/// service started without the launcher marks steady [`STANDALONE_WARM_UP_NS`] after start.
pub struct WarmUp {
    started_ns: u64,
    stack_ready_ns: Option<u64>,
    next_check_ns: u64,
    own_file: Option<PathBuf>,
    stack_file: PathBuf,
}

/// Warm-up of a service whose launcher never announces the stack.
pub const STANDALONE_WARM_UP_NS: u64 = 10_000_000_000;

/// Name of the file the launcher writes once every service is ready.
pub const STACK_READY: &str = "stack.ready";

/// The readiness file of service `name` in the run folder `out`.
pub fn ready_file(out: &std::path::Path, name: &str) -> PathBuf {
    out.join("proc").join(format!("{name}.ready"))
}

impl WarmUp {
    /// Warm-up of the service `ctx` whose loop started at `started_ns`.
    pub fn new(ctx: &Context, started_ns: u64) -> WarmUp {
        WarmUp {
            started_ns,
            stack_ready_ns: None,
            next_check_ns: 0,
            own_file: Some(ready_file(&ctx.out, &ctx.name)),
            stack_file: ctx.out.join("proc").join(STACK_READY),
        }
    }

    /// The warm-up of a process that is not one of the stack's services (the recorder):
    /// the same steady-state rule, but it writes no readiness file, which the launcher
    /// neither waits for nor removes.
    pub fn without_ready_file(ctx: &Context, started_ns: u64) -> WarmUp {
        WarmUp {
            own_file: None,
            ..WarmUp::new(ctx, started_ns)
        }
    }

    /// Call every loop iteration; cheap once steady.
    pub fn tick(&mut self, now_ns: u64) {
        if crate::alloc::is_steady() {
            return;
        }
        if let Some(own) = self.own_file.take() {
            if let Err(e) = crate::report::write_atomic(&own, b"") {
                log::warn!("cannot write {}: {e}", own.display());
            }
            log::info!("ready");
        }
        if self.stack_ready_ns.is_none() && now_ns >= self.next_check_ns {
            if self.stack_file.exists() {
                self.stack_ready_ns = Some(now_ns);
            }
            self.next_check_ns = now_ns + 100_000_000;
        }
        let since_start = now_ns.saturating_sub(self.started_ns);
        let assembled = match self.stack_ready_ns {
            Some(t) => now_ns.saturating_sub(t) >= 1_000_000_000,
            None => since_start >= STANDALONE_WARM_UP_NS,
        };
        if since_start >= WARM_UP_NS && assembled {
            crate::alloc::mark_steady();
            // Counted: a log line in the steady state allocates nothing (the exit report's
            // `steady_allocs` includes this line).
            log::info!("steady state: allocations are counted from now");
        }
    }
}
