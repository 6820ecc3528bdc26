//! `soccer experiment`: does learning make the team play better, on games it did not learn
//! from? (The paper's §5.2, Fig. 9–11 and Table 2, redone so that they could show it.)
//!
//! * **Training** (`--seeds` training seeds 1, 2, …): each of Q(λ), minimax-Q and Zero-Sum
//!   Q(λ) learns against each opponent for `--rounds` rounds, as `soccer train` does.
//! * **Evaluation** (`--eval-seeds` held-out seeds from `--first-eval-seed`, which no
//!   training or tuning used): at round 0 and every `--eval-every` rounds, the learner's
//!   frozen, greedy copy (no learning, no exploration) plays every evaluation seed. Those
//!   evaluations are the learning curves. The 9 fixed choices (normal / middle, the default,
//!   among them) play the same seeds the same way, and `rule-based` plays `basic` on them.
//! * **Comparisons**: declared in `experiment.json` before any game (the plan); each is a
//!   paired t-test over the evaluation seeds, Holm-adjusted over the family, with a
//!   Bonferroni interval (confidence 1 − α / m). A learner's figure on a seed is its mean
//!   over the training seeds. Table 2's comparison is the last checkpoint against round 0
//!   (trained against untrained, both frozen and greedy).
//! * **Resume**: each finished job is saved in `DIR/jobs/` at once. Run the same command
//!   again after Ctrl-C and only the unfinished jobs are played. `experiment.json` holds no
//!   wall time: the same plan gives the same bytes, whatever the workers, the job order, or
//!   how often the run was resumed.
//!
//! Writes `DIR/experiment.json`, `DIR/report.md`, the figures (SVG), `DIR/jobs/`, and each
//! learner's final policy under `DIR/policies/`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{bail, Context as _};
use field_sim::opponents::OpponentKind;
use serde_json::{json, Value};
use strategy::learned::{Algorithm, AlphaSchedule, Choice, MinOver, Rewards, StateCoding};

use crate::choices::{choice_arg_name, EVALUATION_SEED_BASE};
use crate::pool::run_parallel;
use crate::train::{rewards_name, ProgressBar};

mod analysis;
mod figures;
mod jobs;
mod report;

use jobs::Job;

/// The learners, in report order.
pub const LEARNERS: [Algorithm; 3] = [
    Algorithm::ZeroSumQLambda,
    Algorithm::MinimaxQ,
    Algorithm::WatkinsQLambda,
];

/// The first evaluation seed of the experiment by default: after every seed `soccer
/// choices` was run on (100001–100200).
pub const FIRST_EVAL_SEED: u64 = 200_001;

/// Arguments of `soccer experiment`.
#[derive(Debug, Clone)]
pub struct ExperimentArgs {
    /// Training rounds of each learner.
    pub rounds: u32,
    /// Training seeds (1 … seeds).
    pub seeds: u32,
    /// Match clock per round (training and evaluation).
    pub round_minutes: f64,
    /// The opponents.
    pub opponents: Vec<OpponentKind>,
    /// Rounds between evaluations.
    pub eval_every: u32,
    /// Evaluation seeds.
    pub eval_seeds: u32,
    /// The first evaluation seed, at least [`EVALUATION_SEED_BASE`].
    pub first_eval_seed: u64,
    /// Rounds per evaluation game.
    pub eval_rounds: u32,
    /// The best fixed choice against an opponent, declared from an earlier run.
    pub best_fixed: Vec<(OpponentKind, Choice)>,
    /// The learners' state coding.
    pub state: StateCoding,
    /// The opponent actions the `min` runs over.
    pub min_over: MinOver,
    /// What the learners are rewarded for.
    pub rewards: Rewards,
    /// The learners' α is multiplied by this after every update (1: constant).
    pub alpha_decay: f64,
    /// One α for all weights, or each weight's own.
    pub alpha_schedule: AlphaSchedule,
    /// Worker threads.
    pub workers: usize,
    /// Output folder.
    pub out: PathBuf,
}

impl Default for ExperimentArgs {
    fn default() -> Self {
        ExperimentArgs {
            rounds: 50,
            seeds: 5,
            round_minutes: 5.0,
            opponents: vec![OpponentKind::RuleBased, OpponentKind::Wall],
            eval_every: 10,
            eval_seeds: 20,
            first_eval_seed: FIRST_EVAL_SEED,
            eval_rounds: 1,
            best_fixed: vec![(OpponentKind::RuleBased, DEFENSE_LEFT)],
            state: StateCoding::Table,
            min_over: MinOver::Observed,
            rewards: Rewards::PAPER,
            alpha_decay: 1.0,
            alpha_schedule: AlphaSchedule::Global,
            workers: 2,
            out: PathBuf::from("out/experiment"),
        }
    }
}

/// Defense / left: the best fixed choice against `rule-based`, confirmed on fresh seeds
/// (100101-100200) with the vision model whose velocities come from vision's tracker
/// (README, "Does the choice matter?"; with the earlier model it was defense / middle).
pub const DEFENSE_LEFT: Choice = Choice {
    formation: shared_types::Formation::Defense,
    defender: shared_types::DefenderPosition::Left,
};

/// What the run does, fixed before any game: the seeds, the checkpoints, the family.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    pub command: String,
    pub rounds: u32,
    pub round_minutes: f64,
    pub opponents: Vec<OpponentKind>,
    pub training_seeds: Vec<u64>,
    pub evaluation_seeds: Vec<u64>,
    pub eval_rounds: u32,
    /// Training rounds after which the frozen policy is evaluated: 0, every `eval_every`,
    /// and the last.
    pub checkpoints: Vec<u32>,
    pub best_fixed: Vec<(OpponentKind, Choice)>,
    pub state: StateCoding,
    pub min_over: MinOver,
    pub rewards: Rewards,
    pub alpha_decay: f64,
    pub alpha_schedule: AlphaSchedule,
    pub out: PathBuf,
}

impl Plan {
    fn new(args: &ExperimentArgs) -> anyhow::Result<Plan> {
        if args.rounds < 1 || args.seeds < 2 || args.eval_seeds < 2 {
            bail!("--rounds must be at least 1, --seeds and --eval-seeds at least 2 (an interval needs two)");
        }
        if args.eval_every < 1 || args.eval_rounds < 1 {
            bail!("--eval-every and --eval-rounds must be at least 1");
        }
        let m = args.round_minutes;
        if !(m.is_finite() && m > 0.0 && m <= 1440.0) {
            bail!("--round-minutes {m}: expected a number in (0, 1440]");
        }
        if args.first_eval_seed < EVALUATION_SEED_BASE {
            bail!(
                "--first-eval-seed {}: evaluation seeds start at {EVALUATION_SEED_BASE} (the seeds below are \
                 training's and the tuning's)",
                args.first_eval_seed
            );
        }
        crate::train::check_alpha_decay(args.alpha_decay)?;
        if args.opponents.is_empty() {
            bail!("--opponents: name at least one");
        }
        for (o, _) in &args.best_fixed {
            if !args.opponents.contains(o) {
                bail!("--best-fixed {}: not one of --opponents", o.name());
            }
        }
        let mut checkpoints: Vec<u32> =
            (0..args.rounds).step_by(args.eval_every as usize).collect();
        checkpoints.push(args.rounds);
        Ok(Plan {
            command: command_line(args),
            rounds: args.rounds,
            round_minutes: args.round_minutes,
            opponents: args.opponents.clone(),
            training_seeds: (1..=args.seeds as u64).collect(),
            evaluation_seeds: (0..args.eval_seeds as u64)
                .map(|k| args.first_eval_seed + k)
                .collect(),
            eval_rounds: args.eval_rounds,
            checkpoints,
            best_fixed: args.best_fixed.clone(),
            state: args.state,
            min_over: args.min_over,
            rewards: args.rewards,
            alpha_decay: args.alpha_decay,
            alpha_schedule: args.alpha_schedule,
            out: args.out.clone(),
        })
    }

    /// Every job, in the plan's order (the order of the results, whatever order they ran in).
    fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for &opponent in &self.opponents {
            for algo in LEARNERS {
                for &seed in &self.training_seeds {
                    jobs.push(Job::Learn {
                        opponent,
                        algo,
                        seed,
                    });
                }
            }
        }
        for &opponent in &self.opponents {
            for choice in crate::choices::all_choices() {
                jobs.push(Job::Fixed { opponent, choice });
            }
        }
        jobs.push(Job::RuleVsBasic);
        jobs
    }

    /// The best fixed choice declared against `o`.
    pub fn best_fixed(&self, o: OpponentKind) -> Option<Choice> {
        self.best_fixed
            .iter()
            .find(|(k, _)| *k == o)
            .map(|(_, c)| *c)
    }

    fn json(&self) -> Value {
        let family = analysis::family(self);
        let mut plan = json!({
            "command": self.command,
            "training_seeds": self.training_seeds,
            "evaluation_seeds": self.evaluation_seeds,
            "rounds": self.rounds,
            "round_minutes": self.round_minutes,
            "eval_rounds": self.eval_rounds,
            "checkpoints": self.checkpoints,
            "opponents": self.opponents.iter().map(|o| o.name()).collect::<Vec<_>>(),
            "learners": LEARNERS.map(|a| a.name()),
            "state": self.state.name(),
            "min_over": self.min_over.name(),
            "best_fixed": self.best_fixed.iter()
                .map(|(o, c)| json!({ "opponent": o.name(), "choice": choice_arg_name(*c) }))
                .collect::<Vec<_>>(),
            "sample": "an evaluation seed's goal difference per round (goals for - against); a learner's is its mean over the training seeds",
            "alpha": analysis::ALPHA,
            "p_adjustment": "holm",
            "intervals": format!("Bonferroni: confidence 1 - {} / {}", analysis::ALPHA, family.len()),
            "m": family.len(),
            "family": family.iter().map(|c| c.name()).collect::<Vec<_>>(),
        });
        // Named only when not the paper's, so plans made before the flag still resume.
        if self.rewards != Rewards::PAPER {
            plan["rewards"] = json!(rewards_name(&self.rewards));
        }
        if self.alpha_decay != 1.0 {
            plan["alpha_decay"] = json!(self.alpha_decay);
        }
        if self.alpha_schedule != AlphaSchedule::Global {
            plan["alpha_schedule"] = json!(self.alpha_schedule.name());
        }
        plan
    }
}

/// What a run did, besides its files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunCounts {
    /// Jobs played in this run.
    pub played: usize,
    /// Jobs whose saved result was taken.
    pub reused: usize,
    /// Saved results that could not be read or were of another plan, played again.
    pub replaced: usize,
    /// Simulated time of every job, seconds.
    pub sim_s: f64,
    /// Wall-clock time of this run, seconds.
    pub wall_s: f64,
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    runtime::report::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// The plan of an existing `experiment.json` must be this one: a resumed run may not mix
/// the jobs of two plans.
fn check_plan(path: &Path, plan: &Value) -> anyhow::Result<bool> {
    let text = match std::fs::read(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let old: Value = serde_json::from_slice(&text).with_context(|| {
        format!(
            "{} is not an experiment report (use another --out, or remove it)",
            path.display()
        )
    })?;
    let old_plan = &old["plan"];
    if old_plan == plan {
        return Ok(true);
    }
    let differs = plan
        .as_object()
        .into_iter()
        .flatten()
        .find(|(k, v)| old_plan.get(k.as_str()) != Some(v))
        .map(|(k, v)| {
            format!(
                "{k}: {} there, {v} here",
                old_plan.get(k.as_str()).unwrap_or(&Value::Null)
            )
        })
        .unwrap_or_else(|| "its plan".into());
    bail!(
        "{} was planned with other arguments ({differs}): use another --out, or the same arguments to resume it",
        path.display()
    )
}

/// A saved result of `job`, if there is a whole one of this plan; `Err` says why a file
/// that is there cannot be taken.
fn saved(path: &Path, spec: &Value) -> Result<Option<Value>, String> {
    let text = match std::fs::read(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e.to_string()),
    };
    let v: Value = serde_json::from_slice(&text).map_err(|e| format!("not JSON ({e})"))?;
    if v["spec"] != *spec {
        return Err("of another plan".into());
    }
    match v.get("result") {
        Some(r) if r.is_object() => Ok(Some(r.clone())),
        _ => Err("no result in it".into()),
    }
}

/// Runs `soccer experiment`; returns what it did.
pub fn experiment(args: &ExperimentArgs) -> anyhow::Result<RunCounts> {
    let started = Instant::now();
    let plan = Plan::new(args)?;
    let out = &args.out;
    let job_dir = out.join("jobs");
    std::fs::create_dir_all(&job_dir).with_context(|| format!("creating {}", job_dir.display()))?;
    let plan_json = plan.json();
    let report_path = out.join("experiment.json");
    if !check_plan(&report_path, &plan_json)? {
        // Declared before any game.
        let declared = json!({ "plan": plan_json, "results": Value::Null });
        write(
            &report_path,
            (serde_json::to_string_pretty(&declared)? + "\n").as_bytes(),
        )?;
    }

    let jobs = plan.jobs();
    let mut results: Vec<Option<Value>> = vec![None; jobs.len()];
    let mut replaced = 0;
    for (job, slot) in jobs.iter().zip(results.iter_mut()) {
        let path = job_dir.join(format!("{}.json", job.name()));
        match saved(&path, &job.spec(&plan)) {
            Ok(r) => *slot = r,
            Err(why) => {
                log::warn!("{}: {why}: playing the job again", path.display());
                replaced += 1;
            }
        }
    }
    let todo: Vec<usize> = (0..jobs.len()).filter(|&i| results[i].is_none()).collect();
    let reused = jobs.len() - todo.len();
    if reused > 0 {
        log::info!(
            "resuming {}: {reused} of {} jobs already done",
            out.display(),
            jobs.len()
        );
    }
    let expected: f64 = todo.iter().map(|&i| jobs[i].expected_ns(&plan)).sum();
    let mut bar = ProgressBar::new("experiment", (expected * 1.02) as u64);
    let done_ns = AtomicU64::new(0);
    let saved_now = AtomicUsize::new(0);
    let mut reported = 0;
    let played = run_parallel(
        todo.len(),
        args.workers,
        |k| {
            let job = &jobs[todo[k]];
            let result = jobs::run(job, &plan, &done_ns)?;
            // Saved at once: a run stopped later keeps it.
            let file = json!({ "spec": job.spec(&plan), "result": result });
            let path = job_dir.join(format!("{}.json", job.name()));
            write(&path, (serde_json::to_string(&file)? + "\n").as_bytes())?;
            saved_now.fetch_add(1, Ordering::Relaxed);
            Ok(result)
        },
        |finished| {
            // A redraw on a terminal; otherwise a line whenever a job has finished. Not once
            // interrupted: the jobs that stop then count as finished.
            if crate::interrupt::check().is_err() {
                return;
            }
            if bar.due() || finished > reported {
                let status = format!("{finished}/{} jobs ({reused} done before)", todo.len());
                if finished > reported {
                    bar.round_done(done_ns.load(Ordering::Relaxed), &status);
                } else {
                    bar.update(done_ns.load(Ordering::Relaxed), &status);
                }
                reported = finished;
            }
        },
    )
    .map_err(|e| {
        if crate::interrupt::is_interrupted(&e) {
            e.context(format!(
                "interrupted; {} of {} jobs are saved in {}, and the same command resumes from them",
                reused + saved_now.load(Ordering::Relaxed),
                jobs.len(),
                job_dir.display()
            ))
        } else {
            e
        }
    })?;
    bar.finish(done_ns.load(Ordering::Relaxed), "done");
    for (k, r) in played.into_iter().enumerate() {
        results[todo[k]] = Some(r);
    }
    let results: Vec<Value> = results
        .into_iter()
        .map(|r| r.unwrap_or(Value::Null))
        .collect();

    let data = analysis::Data::new(&plan, &jobs, &results)?;
    let analysed = analysis::results(&plan, &data);
    let doc = json!({ "plan": plan_json, "results": analysed });
    write(
        &report_path,
        (serde_json::to_string_pretty(&doc)? + "\n").as_bytes(),
    )?;
    let figures = figures::write_all(&plan, &data, &analysed)?;
    let counts = RunCounts {
        played: todo.len(),
        reused,
        replaced,
        sim_s: data.sim_ns as f64 * 1e-9,
        wall_s: started.elapsed().as_secs_f64(),
    };
    let md = report::markdown(&plan, &doc, &figures, &counts);
    write(&out.join("report.md"), md.as_bytes())?;
    Ok(counts)
}

/// `--best-fixed`: `OPPONENT=CHOICE` (`rule-based=defense/middle`), or `none`.
pub fn best_fixed_arg(s: &str) -> Result<Option<(OpponentKind, Choice)>, String> {
    if s == "none" {
        return Ok(None);
    }
    let (o, c) = s.split_once('=').ok_or_else(|| {
        format!("{s:?}: expected OPPONENT=CHOICE (rule-based=defense/middle) or none")
    })?;
    let opponent: OpponentKind = o.parse().map_err(|e| format!("{o:?}: {e}"))?;
    let choice = crate::choices::choice_by_arg_name(c)
        .ok_or_else(|| format!("{c:?}: expected a formation/defender such as defense/middle"))?;
    Ok(Some((opponent, choice)))
}

/// The command that reproduces `args`'s `experiment.json`.
fn command_line(args: &ExperimentArgs) -> String {
    let names = |v: &[OpponentKind]| v.iter().map(|o| o.name()).collect::<Vec<_>>().join(",");
    let mut line = format!(
        "soccer experiment --rounds {} --seeds {} --round-minutes {} --opponents {} --eval-every {} \
         --eval-seeds {} --first-eval-seed {} --eval-rounds {} --state {} --min-over {}",
        args.rounds,
        args.seeds,
        args.round_minutes,
        names(&args.opponents),
        args.eval_every,
        args.eval_seeds,
        args.first_eval_seed,
        args.eval_rounds,
        args.state.name(),
        args.min_over.name(),
    );
    if args.rewards != Rewards::PAPER {
        line += &format!(" --rewards {}", rewards_name(&args.rewards));
    }
    if args.alpha_decay != 1.0 {
        line += &format!(" --alpha-decay {}", args.alpha_decay);
    }
    if args.alpha_schedule != AlphaSchedule::Global {
        line += &format!(" --alpha-schedule {}", args.alpha_schedule);
    }
    if !args.best_fixed.is_empty() {
        let best: Vec<String> = args
            .best_fixed
            .iter()
            .map(|(o, c)| format!("{}={}", o.name(), choice_arg_name(*c)))
            .collect();
        line += &format!(" --best-fixed {}", best.join(","));
    }
    line
}

/// `soccer experiment` from the command line; returns the exit code.
pub fn experiment_command(args: ExperimentArgs) -> i32 {
    match experiment(&args) {
        Ok(c) => {
            println!(
                "experiment: {} jobs played, {} taken from an earlier run; {:.0} simulated hours; report in {}",
                c.played,
                c.reused,
                c.sim_s / 3600.0,
                args.out.join("report.md").display()
            );
            0
        }
        Err(e) if crate::interrupt::is_interrupted(&e) => {
            log::warn!("soccer experiment: {e}");
            crate::interrupt::EXIT_CODE
        }
        Err(e) => {
            log::error!("soccer experiment: {e:#}");
            1
        }
    }
}
