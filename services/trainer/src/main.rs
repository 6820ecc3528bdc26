//! `soccer-trainer`: the headless trainer's binary. Users run it as `soccer train …` and
//! `soccer experiment …` (the launcher passes every argument through), so its usage lines
//! name `soccer`.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "soccer",
    bin_name = "soccer",
    version,
    about = "The headless trainer of soccer-stack: `soccer train`, `soccer choices` and `soccer experiment`"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train the formation learners headless (field-sim and strategy in one process, no
    /// clock) and write DIR/scores.csv, DIR/policy.*.json, DIR/curve.svg, DIR/summary.json.
    Train {
        /// The learning rule.
        #[arg(long, value_parser = trainer::train::algorithm_arg())]
        algo: strategy::learned::Algorithm,
        /// How the learners see the ball's state (recorded in the policy files).
        #[arg(long, value_parser = trainer::train::state_arg(), default_value = "table")]
        state: strategy::learned::StateCoding,
        /// The opponent actions the min of Zero-Sum Q(λ) and minimax-Q's matrix games run
        /// over (recorded in the policy files).
        #[arg(long, value_parser = trainer::train::min_over_arg(), default_value = "observed")]
        min_over: strategy::learned::MinOver,
        /// What the learners are rewarded for.
        #[arg(long, value_parser = trainer::train::rewards_arg(), default_value = "paper")]
        rewards: strategy::learned::Rewards,
        /// The learners' step size α is multiplied by this after every update (1: constant,
        /// the default).
        #[arg(long, default_value_t = 1.0)]
        alpha_decay: f64,
        /// One α for all weights, or each weight's own, falling with its visits.
        #[arg(long, value_parser = trainer::train::alpha_schedule_arg(), default_value = "global")]
        alpha_schedule: strategy::learned::AlphaSchedule,
        /// The opposing team.
        #[arg(long, value_enum)]
        opponent: field_sim::opponents::OpponentKind,
        /// Rounds to play.
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        rounds: u32,
        /// Match clock per round, minutes.
        #[arg(long, default_value_t = 10.0)]
        round_minutes: f64,
        /// Seed of everything (same seed, same scores).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Whether the choice of formation matters: each of the 9 fixed choices against each
    /// opponent on held-out seeds, compared with normal / middle (Holm-adjusted):
    /// DIR/choices.md, DIR/choices.json.
    Choices {
        /// The opponents, comma-separated.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "basic,rule-based,wing"
        )]
        opponents: Vec<field_sim::opponents::OpponentKind>,
        /// Evaluation seeds (held out: from --first-seed on).
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(2..))]
        seeds: u32,
        /// The first evaluation seed (100001 or above: the seeds below are for training and
        /// tuning). A confirmatory run takes seeds that no earlier run used.
        #[arg(long, default_value_t = trainer::choices::EVALUATION_SEED_BASE)]
        first_seed: u64,
        /// Only these choices (and normal/middle) are played and compared, e.g.
        /// defense/middle,attack/right; by default all 9.
        #[arg(long, value_delimiter = ',', value_parser = trainer::choices::choice_arg())]
        choices: Vec<strategy::learned::Choice>,
        /// A policy saved by `soccer train` (DIR or DIR/policy), played frozen and greedily
        /// (no learning, no exploration) against normal/middle; without --choices, only it.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// Rounds per seed and choice.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        rounds: u32,
        /// Match clock per round, minutes.
        #[arg(long, default_value_t = 5.0)]
        round_minutes: f64,
        /// Worker threads (results do not depend on it).
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=64))]
        workers: u32,
        /// The output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Does learning make the team better? Each learner trains against each opponent; its
    /// frozen greedy policy is evaluated on held-out seeds every few rounds beside the 9
    /// fixed choices; the declared family of comparisons is Holm-adjusted. Writes
    /// DIR/experiment.json, DIR/report.md and figures; after Ctrl-C the same command resumes.
    Experiment {
        /// Training rounds of each learner.
        #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..))]
        rounds: u32,
        /// Training seeds (1, 2, ...): independent training runs of each learner.
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(2..))]
        seeds: u32,
        /// Match clock per round (training and evaluation), minutes.
        #[arg(long, default_value_t = 5.0)]
        round_minutes: f64,
        /// The opponents, comma-separated.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "rule-based,wall"
        )]
        opponents: Vec<field_sim::opponents::OpponentKind>,
        /// Training rounds between evaluations of the frozen policy.
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
        eval_every: u32,
        /// Held-out evaluation seeds.
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(2..))]
        eval_seeds: u32,
        /// The first evaluation seed (100001 or above; `soccer choices` used 100001-100200).
        #[arg(long, default_value_t = trainer::experiment::FIRST_EVAL_SEED)]
        first_eval_seed: u64,
        /// Rounds per evaluation game.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        eval_rounds: u32,
        /// The best fixed choice per opponent, declared from an earlier run, e.g.
        /// rule-based=defense/left (the default, for the opponents played); `none` for none.
        #[arg(long, value_delimiter = ',', value_parser = trainer::experiment::best_fixed_arg)]
        best_fixed: Option<
            Vec<
                Option<(
                    field_sim::opponents::OpponentKind,
                    strategy::learned::Choice,
                )>,
            >,
        >,
        /// How the learners see the ball's state.
        #[arg(long, value_parser = trainer::train::state_arg(), default_value = "table")]
        state: strategy::learned::StateCoding,
        /// The opponent actions the min runs over.
        #[arg(long, value_parser = trainer::train::min_over_arg(), default_value = "observed")]
        min_over: strategy::learned::MinOver,
        /// What the learners are rewarded for.
        #[arg(long, value_parser = trainer::train::rewards_arg(), default_value = "paper")]
        rewards: strategy::learned::Rewards,
        /// The learners' step size α is multiplied by this after every update (1: constant,
        /// the default).
        #[arg(long, default_value_t = 1.0)]
        alpha_decay: f64,
        /// One α for all weights, or each weight's own, falling with its visits.
        #[arg(long, value_parser = trainer::train::alpha_schedule_arg(), default_value = "global")]
        alpha_schedule: strategy::learned::AlphaSchedule,
        /// Worker threads (independent jobs; results do not depend on it).
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=64))]
        workers: u32,
        /// The output folder (run the same command on it again to resume).
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() {
    // As in `soccer`, which runs this binary: every file written is owner-only.
    runtime::security::set_private_umask();
    runtime::logger::init_or_exit("soccer-trainer");
    let cli: Cli = runtime::args::parse_or_exit();
    // Ctrl-C stops at the next round and exits 130; a second one ends the process at once.
    trainer::interrupt::install();
    let code = match cli.command {
        Command::Train {
            algo,
            state,
            min_over,
            rewards,
            alpha_decay,
            alpha_schedule,
            opponent,
            rounds,
            round_minutes,
            seed,
            out,
        } => trainer::train::train_command(trainer::train::TrainArgs {
            algo,
            state,
            min_over,
            rewards,
            alpha_decay,
            alpha_schedule,
            opponent,
            rounds,
            round_minutes,
            seed,
            out,
        }),
        Command::Experiment {
            rounds,
            seeds,
            round_minutes,
            opponents,
            eval_every,
            eval_seeds,
            first_eval_seed,
            eval_rounds,
            best_fixed,
            state,
            min_over,
            rewards,
            alpha_decay,
            alpha_schedule,
            workers,
            out,
        } => {
            let best_fixed = match best_fixed {
                Some(v) => v.into_iter().flatten().collect(),
                None => trainer::experiment::ExperimentArgs::default()
                    .best_fixed
                    .into_iter()
                    .filter(|(o, _)| opponents.contains(o))
                    .collect(),
            };
            trainer::experiment::experiment_command(trainer::experiment::ExperimentArgs {
                rounds,
                seeds,
                round_minutes,
                opponents,
                eval_every,
                eval_seeds,
                first_eval_seed,
                eval_rounds,
                best_fixed,
                state,
                min_over,
                rewards,
                alpha_decay,
                alpha_schedule,
                workers: workers as usize,
                out,
            })
        }
        Command::Choices {
            opponents,
            seeds,
            first_seed,
            choices,
            policy,
            rounds,
            round_minutes,
            workers,
            out,
        } => trainer::choices::choices_command(trainer::choices::ChoicesArgs {
            opponents,
            seeds,
            first_seed,
            choices,
            policy,
            rounds,
            round_minutes,
            workers: workers as usize,
            out,
        }),
    };
    std::process::exit(code)
}
