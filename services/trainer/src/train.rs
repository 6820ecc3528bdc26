//! `soccer train`: headless training of the formation learners (the paper's §2.2 and §3)
//! against a built-in opponent, as fast as the machine goes ([`crate::headless`]).
//!
//! Writes to `--out DIR`:
//! * `scores.csv`: `round,goals_for,goals_against`, one line per round;
//! * `policy.helpers.json`, `policy.defender.json`: the learnt tables (the learning crate's
//!   versioned policy format, with algorithm and encoding id, checksummed);
//! * `curve.svg`: goals for and against per round with their regression lines (Fig. 9);
//! * `summary.json`: the arguments, totals, trend, learner counters, each learner's
//!   `coverage` (below) and `sim_speedup` (simulated seconds per wall-clock second;
//!   `cpu_speedup` per second of this thread's CPU time, which other load on the machine
//!   does not lower).
//!
//! `--state table|tiles` chooses the state coding (the 864-state table or the tile coder,
//! [`strategy::learned::StateCoding`]), `--min-over observed|all` the opponent actions the
//! `min` runs over ([`strategy::learned::MinOver`]); both are recorded in the policy files.
//!
//! `coverage` (the learning crate's `Coverage`, one per learner): rows are the
//! table's states or the tile coder's tiles; the fraction of rows visited, of entries
//! `(row, a, o)` trained directly and of entries changed at all (traces reach more), of
//! `(row, o)` pairs whose opponent action was observed, and the distribution of visits per
//! visited row. A visit of a row is a decision whose step was learnt from with the ball in
//! that state (or tile; one tile per tiling): each completed step is one decision and one
//! update of each learner, and the step a round's end cuts is not learnt from. Beside them,
//! `greedy_choices` (the decisions that did not explore) and `greedy_choices_tied` (those
//! a tie between actions decided, broken at random).
//!
//! The same seed gives the same `scores.csv` and the same tables: everything is seeded
//! (rounds by [`crate::headless::round_seed`]) and nothing depends on the wall clock.

use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use field_sim::opponents::OpponentKind;
use strategy::learned::{
    Algorithm, AlphaSchedule, Choice, FormationPolicy, LearnParams, LearnerRole, MinOver,
    PolicyOptions, PolicyStats, Rewards, StateCoding,
};

use crate::headless::{play_round, round_seed, OurTeam, RoundConfig, RoundResult, VisionModel};
use charts::line::{self as plot, Chart, Series, PALETTE};

/// `--algo`: an [`Algorithm`] by its [name](Algorithm::name), each listed with a line of
/// help (`soccer train --help`).
pub fn algorithm_arg() -> impl clap::builder::TypedValueParser<Value = Algorithm> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser as _};
    PossibleValuesParser::new(Algorithm::ALL.map(|a| {
        PossibleValue::new(a.name()).help(match a {
            Algorithm::ZeroSumQLambda => "The paper's Zero-Sum Q(λ)",
            Algorithm::WatkinsQLambda => "Watkins's Q(λ)",
            Algorithm::MinimaxQ => "Littman's minimax-Q",
        })
    }))
    .try_map(|name| name.parse::<Algorithm>())
}

/// `--state`: a [`StateCoding`] by its [name](StateCoding::name), each with a line of help.
pub fn state_arg() -> impl clap::builder::TypedValueParser<Value = StateCoding> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser as _};
    PossibleValuesParser::new(StateCoding::ALL.map(|c| {
        PossibleValue::new(c.name()).help(match c {
            StateCoding::Table => "The 864-state table (6 x 9 grid, bipolar speed, 8 directions)",
            StateCoding::Tiles => "Linear tile coding of the same variables, 8 offset tilings",
            StateCoding::Single => {
                "One state whatever the ball does (an ablation, not the paper's: a bandit)"
            }
        })
    }))
    .try_map(|name| name.parse::<StateCoding>())
}

/// The reward sets `--rewards` names, with a line of help each.
pub const REWARD_SETS: [(&str, Rewards, &str); 2] = [
    (
        "paper",
        Rewards::PAPER,
        "The paper's: goals, and +0.5 / +1 when a helper / the defender becomes the attacker",
    ),
    (
        "goals",
        Rewards::GOALS,
        "Goals only, +1 / -1, for both learners",
    ),
];

/// Checks `--alpha-decay`: a number in (0, 1].
pub fn check_alpha_decay(d: f64) -> anyhow::Result<()> {
    if !(d.is_finite() && d > 0.0 && d <= 1.0) {
        bail!("--alpha-decay {d}: expected a number in (0, 1]");
    }
    Ok(())
}

/// The name of `r` in [`REWARD_SETS`] (`"custom"` for another).
pub fn rewards_name(r: &Rewards) -> &'static str {
    REWARD_SETS
        .iter()
        .find(|(_, x, _)| x == r)
        .map_or("custom", |(n, _, _)| n)
}

/// `--rewards`: one of [`REWARD_SETS`] by its name.
pub fn rewards_arg() -> impl clap::builder::TypedValueParser<Value = Rewards> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser as _};
    PossibleValuesParser::new(REWARD_SETS.map(|(n, _, help)| PossibleValue::new(n).help(help))).map(
        |name: String| {
            REWARD_SETS
                .iter()
                .find(|(n, _, _)| *n == name)
                .map_or(Rewards::PAPER, |(_, r, _)| *r)
        },
    )
}

/// `--min-over`: a [`MinOver`] by its [name](MinOver::name), each with a line of help.
pub fn min_over_arg() -> impl clap::builder::TypedValueParser<Value = MinOver> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser as _};
    PossibleValuesParser::new(MinOver::ALL.map(|m| {
        PossibleValue::new(m.name()).help(match m {
            MinOver::All => "Every opponent action, as published (Fig. 5, Littman)",
            MinOver::Observed => "The opponent actions observed in the state (all where none is)",
        })
    }))
    .try_map(|name| name.parse::<MinOver>())
}

/// `--alpha-schedule`: the names of [`AlphaSchedule`], with what each means.
pub fn alpha_schedule_arg() -> impl clap::builder::TypedValueParser<Value = AlphaSchedule> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser as _};
    PossibleValuesParser::new(AlphaSchedule::ALL.map(|s| {
        PossibleValue::new(s.name()).help(match s {
            AlphaSchedule::Global => "One alpha for every weight (times --alpha-decay per update)",
            AlphaSchedule::Visits => {
                "Each weight's own: alpha / (1 + alpha (n - 1)) after its n-th update"
            }
        })
    }))
    .try_map(|name| name.parse::<AlphaSchedule>())
}

/// Arguments of `soccer train`.
#[derive(Debug, Clone)]
pub struct TrainArgs {
    /// Learning rule.
    pub algo: Algorithm,
    /// State coding.
    pub state: StateCoding,
    /// The opponent actions of the `min`.
    pub min_over: MinOver,
    /// What the learners are rewarded for.
    pub rewards: Rewards,
    /// α is multiplied by this after every update (1: constant).
    pub alpha_decay: f64,
    /// One α for all weights, or each weight's own.
    pub alpha_schedule: AlphaSchedule,
    /// Opponent.
    pub opponent: OpponentKind,
    /// Rounds to play.
    pub rounds: u32,
    /// Match clock per round.
    pub round_minutes: f64,
    /// Seed of everything.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
}

/// What one team plays with, and for how long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    /// Opponent.
    pub opponent: OpponentKind,
    /// Rounds.
    pub rounds: u32,
    /// Match clock per round.
    pub round_minutes: f64,
    /// Seed: round `r` plays world seed `round_seed(seed, r)`.
    pub seed: u64,
    /// Vision model.
    pub vision: VisionModel,
}

/// The result of [`play_rounds`].
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// Per round.
    pub rounds: Vec<RoundResult>,
    /// Simulated time of all rounds.
    pub sim_ns: u64,
    /// Wall-clock time.
    pub wall_s: f64,
    /// CPU time of the calling thread.
    pub cpu_s: f64,
}

/// CPU time of the calling thread, in seconds.
pub fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc == 0 {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        0.0
    }
}

/// A fresh learning policy of `algo` with the default [`LearnParams`] (the options' seed is
/// `seed`).
pub fn new_policy(algo: Algorithm, seed: u64) -> anyhow::Result<FormationPolicy> {
    new_policy_with(algo, seed, &LearnParams::default(), Rewards::PAPER)
}

/// A fresh learning policy of `algo` with `params`, learning from `rewards`.
pub fn new_policy_with(
    algo: Algorithm,
    seed: u64,
    params: &LearnParams,
    rewards: Rewards,
) -> anyhow::Result<FormationPolicy> {
    let options = PolicyOptions {
        seed,
        rewards,
        ..PolicyOptions::default()
    };
    Ok(FormationPolicy::learning(pitch(), algo, params, options)?)
}

/// The untrained, non-learning team: Normal formation, middle defender, always.
pub fn fixed_policy() -> FormationPolicy {
    FormationPolicy::fixed(pitch(), Choice::DEFAULT)
}

/// The 5-vs-5 field every headless game is played on.
pub fn pitch() -> shared_types::FieldGeometry {
    field_sim::world::WorldConfig::new(5, OpponentKind::Still, 0).geometry
}

/// The options of a frozen, greedy policy (no learning, no exploration), its tie-breaking
/// draws seeded by `seed`.
pub fn frozen_options(seed: u64) -> PolicyOptions {
    PolicyOptions {
        learn: false,
        explore: false,
        rewards: Rewards::PAPER,
        seed,
    }
}

/// Plays `spec.rounds` rounds with `policy` (which keeps learning across rounds if it
/// learns). `on_round` is called after each round; `progress` with the simulated time of
/// the run so far, about once per simulated second.
pub fn play_rounds(
    spec: &RunSpec,
    policy: &mut FormationPolicy,
    on_round: &mut dyn FnMut(u32, &RoundResult),
    progress: &mut dyn FnMut(u64),
) -> anyhow::Result<RunOutcome> {
    let started = Instant::now();
    let cpu0 = thread_cpu_s();
    let mut rounds = Vec::with_capacity(spec.rounds as usize);
    let mut sim_ns = 0u64;
    for r in 0..spec.rounds {
        let cfg = RoundConfig {
            vision: spec.vision,
            ..RoundConfig::new(
                spec.opponent,
                spec.round_minutes,
                round_seed(spec.seed, r as u64),
            )
        };
        let base = sim_ns;
        crate::interrupt::check()?;
        let res = play_round(&cfg, OurTeam::Strategy(policy), &mut |t| progress(base + t))?;
        sim_ns += res.sim_ns;
        on_round(r, &res);
        rounds.push(res);
    }
    Ok(RunOutcome {
        rounds,
        sim_ns,
        wall_s: started.elapsed().as_secs_f64(),
        cpu_s: thread_cpu_s() - cpu0,
    })
}

/// A one-line progress bar on stderr (a line per round when stderr is not a terminal).
pub struct ProgressBar {
    total_sim_ns: u64,
    started: Instant,
    last_draw: Instant,
    tty: bool,
    label: String,
    finished: bool,
}

impl ProgressBar {
    /// A bar for `total_sim_ns` of (expected) simulated time.
    pub fn new(label: impl Into<String>, total_sim_ns: u64) -> ProgressBar {
        let now = Instant::now();
        ProgressBar {
            total_sim_ns: total_sim_ns.max(1),
            started: now,
            last_draw: now,
            tty: std::io::stderr().is_terminal(),
            label: label.into(),
            finished: false,
        }
    }

    /// Whether [`ProgressBar::update`] would draw now (a terminal, and 100 ms since the
    /// last draw): lets a caller skip formatting its status.
    pub fn due(&self) -> bool {
        self.tty && self.last_draw.elapsed().as_millis() >= 100
    }

    /// Redraws (at most ten times a second) with `sim_ns` done and a status text.
    pub fn update(&mut self, sim_ns: u64, status: &str) {
        if !self.due() {
            return;
        }
        self.last_draw = Instant::now();
        self.draw(sim_ns, status);
    }

    fn draw(&self, sim_ns: u64, status: &str) {
        let frac = (sim_ns as f64 / self.total_sim_ns as f64).clamp(0.0, 1.0);
        let width = 30;
        let filled = (frac * width as f64).round() as usize;
        let wall = self.started.elapsed().as_secs_f64().max(1e-9);
        let speed = sim_ns as f64 * 1e-9 / wall;
        let eta = if frac > 0.0 {
            wall * (1.0 - frac) / frac
        } else {
            0.0
        };
        let line = format!(
            "{} [{}{}] {:>3.0}%  {status}  {:.0}x  eta {:.0}s",
            self.label,
            "#".repeat(filled),
            "-".repeat(width - filled),
            frac * 100.0,
            speed,
            eta
        );
        let mut err = std::io::stderr();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K{line}");
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }

    /// A round is over: on a terminal redraws, else prints a line.
    pub fn round_done(&mut self, sim_ns: u64, status: &str) {
        if self.tty {
            self.update(sim_ns, status);
        } else {
            self.draw(sim_ns, status);
        }
    }

    /// Ends the bar (a newline on a terminal).
    pub fn finish(&mut self, sim_ns: u64, status: &str) {
        if self.tty {
            self.draw(sim_ns, status);
            let _ = writeln!(std::io::stderr());
        }
        self.finished = true;
    }
}

impl Drop for ProgressBar {
    /// A bar left unfinished (an error, Ctrl-C) ends its line, so that what is printed next
    /// starts on a line of its own.
    fn drop(&mut self) {
        if self.tty && !self.finished {
            let _ = writeln!(std::io::stderr());
        }
    }
}

/// `scores.csv` of a run.
pub fn scores_csv(rounds: &[RoundResult]) -> String {
    let mut s = String::from("round,goals_for,goals_against\n");
    for (i, r) in rounds.iter().enumerate() {
        s.push_str(&format!("{},{},{}\n", i + 1, r.goals_for, r.goals_against));
    }
    s
}

/// The curve of a run: goals for and against per round and their trend lines.
pub fn curve_chart(title: &str, rounds: &[RoundResult]) -> Chart {
    let gf: Vec<(f64, f64)> = rounds
        .iter()
        .enumerate()
        .map(|(i, r)| ((i + 1) as f64, r.goals_for as f64))
        .collect();
    let ga: Vec<(f64, f64)> = rounds
        .iter()
        .enumerate()
        .map(|(i, r)| ((i + 1) as f64, r.goals_against as f64))
        .collect();
    let mut series = vec![
        Series {
            markers: true,
            ..Series::line("goals for", gf.clone(), PALETTE[0])
        },
        Series {
            markers: true,
            ..Series::line("goals against", ga.clone(), PALETTE[1])
        },
    ];
    series.extend(Series::regression_of("for", &gf, PALETTE[0]));
    series.extend(Series::regression_of("against", &ga, PALETTE[1]));
    Chart {
        title: title.to_string(),
        x_label: "round".into(),
        y_label: "goals per round".into(),
        series,
        bands: Vec::new(),
        y_from_zero: true,
    }
}

fn stats_json(s: &PolicyStats) -> serde_json::Value {
    serde_json::json!({
        "decisions": s.decisions,
        "transitions": s.transitions,
        "attacker_changes": s.attacker_changes,
        "helper_became_attacker": s.helper_became_attacker,
        "defender_became_attacker": s.defender_became_attacker,
        "formations": {"attack": s.formations[0], "normal": s.formations[1], "defense": s.formations[2]},
        "defender_positions": {
            "left": s.defender_positions[0], "middle": s.defender_positions[1], "right": s.defender_positions[2],
        },
    })
}

/// `{"helpers": …, "defender": …}` of each learner's coverage and greedy choices
/// (`null` when fixed).
fn coverage_json(policy: &FormationPolicy) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    for role in LearnerRole::ALL {
        if let Some(l) = policy.learner(role) {
            let mut c = serde_json::to_value(l.coverage()).unwrap_or_default();
            if let Some(c) = c.as_object_mut() {
                let g = l.greedy_choices();
                c.insert("greedy_choices".into(), g.greedy.into());
                c.insert("greedy_choices_tied".into(), g.tied.into());
            }
            map.insert(role.name().to_string(), c);
        }
    }
    if map.is_empty() {
        serde_json::Value::Null
    } else {
        serde_json::Value::Object(map)
    }
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    runtime::report::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// Runs `soccer train`; returns the summary written.
pub fn train(args: &TrainArgs) -> anyhow::Result<serde_json::Value> {
    if !(args.round_minutes.is_finite() && args.round_minutes > 0.0 && args.round_minutes <= 1440.0)
    {
        bail!(
            "--round-minutes {}: expected a number in (0, 1440]",
            args.round_minutes
        );
    }
    if args.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    check_alpha_decay(args.alpha_decay)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let spec = RunSpec {
        opponent: args.opponent,
        rounds: args.rounds,
        round_minutes: args.round_minutes,
        seed: args.seed,
        vision: VisionModel::MEASURED,
    };
    let params = LearnParams {
        state: args.state,
        min_over: args.min_over,
        alpha_decay: args.alpha_decay,
        alpha_schedule: args.alpha_schedule,
        ..LearnParams::default()
    };
    let mut policy = new_policy_with(args.algo, args.seed, &params, args.rewards)?;
    let expected_ns = (args.rounds as f64 * args.round_minutes * 60e9 * 1.05) as u64;
    let mut bar = ProgressBar::new(
        format!("train {} vs {}", args.algo, args.opponent),
        expected_ns,
    );
    let (mut gf, mut ga) = (0u32, 0u32);
    let mut done_ns = 0u64;
    let rounds_total = args.rounds;
    let bar_cell = std::cell::RefCell::new(&mut bar);
    let score = std::cell::Cell::new((0u32, 0u32, 0u32));
    let outcome = play_rounds(
        &spec,
        &mut policy,
        &mut |r, res| {
            gf += res.goals_for;
            ga += res.goals_against;
            done_ns += res.sim_ns;
            score.set((r + 1, gf, ga));
            bar_cell.borrow_mut().round_done(
                done_ns,
                &format!(
                    "round {}/{rounds_total}  last {}:{}  total {gf}:{ga}",
                    r + 1,
                    res.goals_for,
                    res.goals_against
                ),
            );
        },
        &mut |t| {
            let mut bar = bar_cell.borrow_mut();
            if bar.due() {
                let (r, f, a) = score.get();
                bar.update(t, &format!("round {}/{rounds_total}  total {f}:{a}", r + 1));
            }
        },
    )?;
    bar.finish(
        outcome.sim_ns,
        &format!("{} rounds  {gf}:{ga}", outcome.rounds.len()),
    );

    write(
        &args.out.join("scores.csv"),
        scores_csv(&outcome.rounds).as_bytes(),
    )?;
    let files = policy
        .save(&args.out, "policy")
        .with_context(|| format!("saving the policy in {}", args.out.display()))?;
    let title = format!(
        "{} vs {}: goals per round ({} min rounds, seed {})",
        args.algo.paper_name(),
        args.opponent,
        args.round_minutes,
        args.seed
    );
    write(
        &args.out.join("curve.svg"),
        plot::render(&curve_chart(&title, &outcome.rounds)).as_bytes(),
    )?;
    let pts = |f: fn(&RoundResult) -> u32| -> Vec<(f64, f64)> {
        outcome
            .rounds
            .iter()
            .enumerate()
            .map(|(i, r)| ((i + 1) as f64, f(r) as f64))
            .collect()
    };
    let trend = |p: Vec<(f64, f64)>| {
        plot::linear_fit(&p).map(|(m, b)| serde_json::json!({"slope_per_round": m, "intercept": b}))
    };
    let sim_s = outcome.sim_ns as f64 * 1e-9;
    let n = outcome.rounds.len().max(1) as f64;
    let summary = serde_json::json!({
        "command": "train",
        "algo": args.algo.name(),
        "opponent": args.opponent.name(),
        "rounds": args.rounds,
        "round_minutes": args.round_minutes,
        "seed": args.seed,
        "state": args.state.name(),
        "min_over": args.min_over.name(),
        "rewards": rewards_name(&args.rewards),
        "encoding": args.state.encoding(),
        "learn_params": {
            "alpha": params.alpha,
            "alpha_decay": params.alpha_decay,
            "alpha_schedule": params.alpha_schedule.name(),
            "gamma": params.gamma,
            "lambda": params.lambda,
            "epsilon": params.epsilon,
        },
        "vision_model": {
            "ball_sigma_mm": spec.vision.ball_sigma_mm,
            "robot_sigma_mm": spec.vision.robot_sigma_mm,
            "heading_sigma_rad": spec.vision.heading_sigma_rad,
            "delay_ms": spec.vision.delay_ns as f64 * 1e-6,
            // Since 5040200; before, the truth's (robots' from their wheel speeds).
            "velocities_from": "vision::Track",
        },
        "physics_step_ms": crate::headless::physics_step_ns() as f64 * 1e-6,
        "goals_for": gf,
        "goals_against": ga,
        "mean_goals_for": gf as f64 / n,
        "mean_goals_against": ga as f64 / n,
        "trend_goals_for": trend(pts(|r| r.goals_for)),
        "trend_goals_against": trend(pts(|r| r.goals_against)),
        "free_balls": outcome.rounds.iter().map(|r| r.free_balls as u64).sum::<u64>(),
        "learner": stats_json(policy.stats()),
        "coverage": coverage_json(&policy),
        "sim_seconds": sim_s,
        "wall_seconds": outcome.wall_s,
        "cpu_seconds": outcome.cpu_s,
        "sim_speedup": sim_s / outcome.wall_s.max(1e-9),
        "cpu_speedup": sim_s / outcome.cpu_s.max(1e-9),
        "files": {
            "scores": "scores.csv",
            "curve": "curve.svg",
            "policy": files.iter().filter_map(|p| p.file_name()).map(|f| f.to_string_lossy().into_owned()).collect::<Vec<_>>(),
        },
    });
    runtime::report::write_json_atomic(&args.out.join("summary.json"), &summary)
        .with_context(|| format!("writing {}", args.out.join("summary.json").display()))?;
    Ok(summary)
}

/// `soccer train` from the command line; returns the exit code.
pub fn train_command(args: TrainArgs) -> i32 {
    match train(&args) {
        Ok(s) => {
            let c = &s["coverage"]["helpers"];
            println!(
                "trained {} ({}, min over {}) vs {}: {} rounds, {}:{} ({:.2} : {:.2} per round), sim_speedup {:.0}x (cpu {:.0}x); wrote {}",
                args.algo,
                args.state,
                args.min_over,
                args.opponent,
                args.rounds,
                s["goals_for"],
                s["goals_against"],
                s["mean_goals_for"].as_f64().unwrap_or(0.0),
                s["mean_goals_against"].as_f64().unwrap_or(0.0),
                s["sim_speedup"].as_f64().unwrap_or(0.0),
                s["cpu_speedup"].as_f64().unwrap_or(0.0),
                args.out.display()
            );
            println!(
                "coverage (helpers): {:.1} % of {} {}, {:.1} % of {} entries visited, {:.1} % of (state, opponent action) pairs observed; {:.1} decisions per visited {} (median {}); {} of {} greedy choices were ties",
                c["rows_visited_fraction"].as_f64().unwrap_or(0.0) * 100.0,
                c["rows"],
                if args.state == StateCoding::Tiles { "tiles" } else { "states" },
                c["entries_visited_fraction"].as_f64().unwrap_or(0.0) * 100.0,
                c["entries"],
                c["row_opponent_pairs_observed_fraction"].as_f64().unwrap_or(0.0) * 100.0,
                c["visits_per_visited_row"]["mean"].as_f64().unwrap_or(0.0),
                if args.state == StateCoding::Tiles { "tile" } else { "state" },
                c["visits_per_visited_row"]["p50"],
                c["greedy_choices_tied"],
                c["greedy_choices"],
            );
            0
        }
        Err(e) if crate::interrupt::is_interrupted(&e) => {
            log::warn!("soccer train: interrupted; nothing was written");
            crate::interrupt::EXIT_CODE
        }
        Err(e) => {
            log::error!("{e:#}");
            1
        }
    }
}
