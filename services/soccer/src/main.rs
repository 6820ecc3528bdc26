//! `soccer`: run the stack.

use std::ffi::OsString;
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
        #[arg(long, env = runtime::args::CONFIG_ENV, default_value = runtime::args::DEFAULT_CONFIG)]
        config: PathBuf,
        /// Stop after this many seconds (default: run until Ctrl-C).
        #[arg(long)]
        duration: Option<f64>,
        /// The opposing team: still | basic | rule-based | wing | mirror | wall | swarm (overrides match.opponent).
        #[arg(long)]
        opponent: Option<String>,
        /// The report folder (default: out/run-<unix time>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The stack prefix (overrides stack.prefix); two stacks need two prefixes.
        #[arg(long)]
        prefix: Option<String>,
        /// The log level of the launcher and every service: error | warn | info | debug |
        /// trace (overrides SOCCER_LOG).
        #[arg(long, value_name = "LEVEL", value_parser = runtime::logger::parse_level_arg)]
        log: Option<log::LevelFilter>,
        /// Record every service's messages to this MCAP file (open it in Foxglove).
        #[arg(long, value_name = "FILE.mcap")]
        record: Option<PathBuf>,
        /// With --record: also record every N-th camera frame (as sensor_msgs/Image).
        #[arg(long, value_name = "N")]
        record_frames: Option<u32>,
    },
    /// Attach to a running stack and show rates, hop latency, loop overruns, links and the
    /// score, refreshed each second (q or Ctrl-C quits).
    Top {
        /// The stack config (for run_dir and prefix).
        #[arg(long, env = runtime::args::CONFIG_ENV, default_value = runtime::args::DEFAULT_CONFIG)]
        config: PathBuf,
        /// The stack prefix (overrides stack.prefix).
        #[arg(long)]
        prefix: Option<String>,
        /// The run's report folder (default: the one the running stack names).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Print one frame and exit.
        #[arg(long)]
        once: bool,
    },
    /// Emergency stop: latch the stop for the prefix and stop every robot; they stay stopped,
    /// across any restart, until `soccer estop --release`. Exits 0 once control confirms.
    Estop {
        /// The stack config (for the prefix).
        #[arg(long, env = runtime::args::CONFIG_ENV, default_value = runtime::args::DEFAULT_CONFIG)]
        config: PathBuf,
        /// The stack prefix (overrides stack.prefix).
        #[arg(long)]
        prefix: Option<String>,
        /// Release the latched stop: the robots may drive again (asks on a terminal).
        #[arg(long)]
        release: bool,
        /// Release without asking.
        #[arg(long, requires = "release")]
        yes: bool,
    },
    /// Run fault scenarios (config/faults/*.toml) against a live stack: DIR/faults.json,
    /// DIR/faults.md and a table; exits 0 only if every scenario passed.
    Faults {
        /// The stack config.
        #[arg(long, env = runtime::args::CONFIG_ENV, default_value = runtime::args::DEFAULT_CONFIG)]
        config: PathBuf,
        /// `all`, or scenario names separated by commas.
        #[arg(long, default_value = "all")]
        scenario: String,
        /// The scenario folder (default: faults/ beside the config).
        #[arg(long)]
        faults_dir: Option<PathBuf>,
        /// The opposing team (default basic).
        #[arg(long)]
        opponent: Option<String>,
        /// The stack prefix (overrides stack.prefix).
        #[arg(long)]
        prefix: Option<String>,
        /// The report folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Print iceoryx2's config file for a stack (the shipped config/iceoryx2.toml is the
    /// default prefix's), so that iceoryx2's tools (`iox2 service list`) see that stack.
    #[command(name = "iox2-config")]
    Iox2Config {
        /// The stack config (for the prefix, when --prefix is not given).
        #[arg(long, env = runtime::args::CONFIG_ENV, default_value = runtime::args::DEFAULT_CONFIG)]
        config: PathBuf,
        /// The stack prefix (overrides stack.prefix).
        #[arg(long)]
        prefix: Option<String>,
    },
    /// Replay a recording (`soccer run --record`): strategy and control on exactly the inputs
    /// each of their wake-ups used, with the recorded clock and no IPC, every team command,
    /// robot command and control status compared bit for bit. Exits 0 if identical, 1 at a
    /// difference (named: message, field, values), 3 if the file was cut off.
    Replay {
        /// The recording.
        file: PathBuf,
        /// Replay under this config instead of the recorded one: the differences are then a
        /// summary of what the change would have done, not a failure.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Also write the report as JSON to this file.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Rebuild a run's latency report from its interval logs alone: DIR/latency/<hop>.hgrm,
    /// DIR/latency/latency.svg and the table (works on a run that was killed).
    Report {
        /// The run's report folder.
        dir: PathBuf,
    },
    /// Train the formation learners headless (field-sim and strategy in one process, no
    /// clock) and write DIR/scores.csv, DIR/policy.*.json, DIR/curve.svg, DIR/summary.json.
    ///
    /// Run by the trainer's own binary (`soccer-trainer`), which parses the arguments.
    #[command(disable_help_flag = true)]
    Train {
        /// Passed through to `soccer-trainer train`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
    /// Whether the choice of formation matters: each of the 9 fixed choices against each
    /// opponent on held-out seeds, compared with normal / middle: DIR/choices.md and .json.
    ///
    /// Run by the trainer's own binary (`soccer-trainer`), which parses the arguments.
    #[command(disable_help_flag = true)]
    Choices {
        /// Passed through to `soccer-trainer choices`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
    /// Does learning make the team better? The learners trained, their frozen policies
    /// evaluated on held-out seeds beside the 9 fixed choices (learning curves, Table 2),
    /// Holm-adjusted: DIR/experiment.json, DIR/report.md, figures; resumes after Ctrl-C.
    ///
    /// Run by the trainer's own binary (`soccer-trainer`), which parses the arguments.
    #[command(disable_help_flag = true)]
    Experiment {
        /// Passed through to `soccer-trainer experiment`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
}

/// `soccer run` refuses to start where the stack's own folders are not private (exit 2).
fn check_run_dirs(config_file: &std::path::Path, prefix: Option<&String>) -> Result<(), i32> {
    // A config that does not load is reported by the run itself, with its own message.
    let Ok(mut config) = runtime::config::StackConfig::load(config_file) else {
        return Ok(());
    };
    if let Some(p) = prefix {
        config.stack.prefix.clone_from(p);
    }
    runtime::security::check_stack_dirs(&config).map_err(|e| {
        log::error!("{e}");
        runtime::config::EXIT_BAD_CONFIG
    })
}

fn main() {
    // Before anything is created: every file of the stack (iceoryx2's in /dev/shm and
    // /tmp/iceoryx2, the lock, reports, logs) is owner-only; the services inherit the mask.
    runtime::security::set_private_umask();
    // Before anything logs or touches iceoryx2: a bad SOCCER_LOG or IOX2_LOG_LEVEL exits 2.
    runtime::logger::init_or_exit("soccer");
    // `soccer train …` and `soccer experiment …` are the trainer's: it gets every argument.
    let argv: Vec<OsString> = std::env::args_os().skip(1).collect();
    if let Some((sub, args)) = soccer::external::trainer_command(&argv) {
        std::process::exit(soccer::external::run_trainer(sub, &args));
    }
    let cli: Cli = runtime::args::parse_or_exit();
    let code = match cli.command {
        Command::Run {
            config,
            duration,
            opponent,
            out,
            prefix,
            log,
            record,
            record_frames,
        } => {
            // Every service gets the launcher's level (the supervisor sets it in each one's
            // environment).
            if let Some(level) = log {
                runtime::logger::set_level(level);
            }
            let [(soccer_var, soccer_level), (iox2_var, iox2_level)] = runtime::logger::child_env();
            log::debug!("every service gets {soccer_var}={soccer_level} {iox2_var}={iox2_level}");
            match (
                soccer::record::check_args(record.as_deref(), record_frames),
                check_run_dirs(&config, prefix.as_ref()),
            ) {
                (Err(e), _) => {
                    log::error!("{e}");
                    runtime::config::EXIT_BAD_CONFIG
                }
                (_, Err(code)) => code,
                (Ok(record), Ok(())) => soccer::launch::run_command(soccer::launch::RunArgs {
                    config,
                    duration_s: duration,
                    opponent,
                    out,
                    prefix,
                    record,
                }),
            }
        }
        Command::Top {
            config,
            prefix,
            dir,
            once,
        } => soccer::top::top_command(soccer::top::TopArgs {
            config,
            prefix,
            dir,
            once,
        }),
        Command::Estop {
            config,
            prefix,
            release,
            yes,
        } => soccer::estop::estop_command(soccer::estop::EStopArgs {
            config,
            prefix,
            release,
            yes,
        }),
        Command::Faults {
            config,
            scenario,
            faults_dir,
            opponent,
            prefix,
            out,
        } => soccer::faults::faults_command(soccer::faults::FaultsArgs {
            config,
            scenario,
            faults_dir,
            out,
            prefix,
            opponent,
        }),
        Command::Iox2Config { config, prefix } => {
            soccer::iox2_config::iox2_config_command(soccer::iox2_config::Iox2ConfigArgs {
                config,
                prefix,
            })
        }
        Command::Report { dir } => soccer::latency_report::report_command(&dir),
        Command::Replay {
            file,
            config,
            report,
        } => soccer::replay::replay_command(soccer::replay::ReplayArgs {
            file,
            config,
            report,
        }),
        // Not reached: `main` hands these to the trainer before parsing (above), so that
        // every argument reaches it untouched.
        Command::Train { args } => soccer::external::run_trainer("train", &args),
        Command::Experiment { args } => soccer::external::run_trainer("experiment", &args),
        Command::Choices { args } => soccer::external::run_trainer("choices", &args),
    };
    if runtime::logger::dropped() > 0 {
        log::warn!(
            "{} log lines could not be written",
            runtime::logger::dropped()
        );
    }
    std::process::exit(code)
}
