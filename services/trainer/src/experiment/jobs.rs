//! The experiments' jobs: the teams of our side, one job per learning curve, Table 2 game
//! and rule-based-vs-basic pair, each deterministic given its seed, run on worker threads.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

use anyhow::Context as _;
use charts::line::PALETTE;
use field_sim::opponents::OpponentKind;
use strategy::learned::{Algorithm, FormationPolicy};

use super::{ExperimentArgs, TABLE2_SEED_OFFSET};
use crate::headless::{play_round, round_seed, OurTeam, RoundConfig, RoundResult, VisionModel};
use crate::train::{fixed_policy, new_policy, play_rounds, ProgressBar, RunSpec};

/// A team of our side in the experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Team {
    /// Normal formation, middle defender, no learning.
    Fixed,
    /// Learning with this rule.
    Learner(Algorithm),
}

impl Team {
    /// The teams, in report order: the paper's three rules in the order of its Fig. 9, then
    /// the fixed team.
    pub const ALL: [Team; 4] = [
        Team::Learner(Algorithm::WatkinsQLambda),
        Team::Learner(Algorithm::MinimaxQ),
        Team::Learner(Algorithm::ZeroSumQLambda),
        Team::Fixed,
    ];

    /// Short name (file names).
    pub fn name(self) -> &'static str {
        match self {
            Team::Fixed => "fixed",
            Team::Learner(a) => a.name(),
        }
    }

    /// Name in the report.
    pub fn label(self) -> &'static str {
        match self {
            Team::Fixed => "untrained fixed (Normal / Middle, no learning)",
            Team::Learner(a) => a.paper_name(),
        }
    }

    pub(super) fn color(self) -> &'static str {
        match self {
            Team::Learner(Algorithm::WatkinsQLambda) => PALETTE[0],
            Team::Learner(Algorithm::MinimaxQ) => PALETTE[2],
            Team::Learner(Algorithm::ZeroSumQLambda) => PALETTE[1],
            Team::Fixed => "#7f7f7f",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Job {
    Curve {
        team: Team,
        opponent: OpponentKind,
        seed: u64,
    },
    RuleVsBasic {
        seed: u64,
    },
    Table2 {
        trained: bool,
        seed: u64,
    },
}

pub(super) enum JobOutput {
    Curve {
        rounds: Vec<RoundResult>,
        policy: Option<Box<FormationPolicy>>,
        sim_ns: u64,
    },
    /// (rule-based goals, basic goals) with rule-based as the opponent, then as our side.
    RuleVsBasic {
        as_them: (u32, u32),
        as_us: (u32, u32),
        sim_ns: u64,
    },
    Table2 {
        rounds: Vec<RoundResult>,
        sim_ns: u64,
    },
}

fn run_job(
    job: Job,
    args: &ExperimentArgs,
    trained: Option<&FormationPolicy>,
    done_ns: &AtomicU64,
) -> anyhow::Result<JobOutput> {
    let mut last = 0u64;
    let mut progress = |t: u64| {
        if t > last {
            done_ns.fetch_add(t - last, Ordering::Relaxed);
            last = t;
        }
    };
    match job {
        Job::Curve {
            team,
            opponent,
            seed,
        } => {
            let mut policy = match team {
                Team::Fixed => fixed_policy(),
                Team::Learner(a) => new_policy(a, seed)?,
            };
            let spec = RunSpec {
                opponent,
                rounds: args.rounds,
                round_minutes: args.round_minutes,
                seed,
                vision: VisionModel::MEASURED,
            };
            let out = play_rounds(&spec, &mut policy, &mut |_, _| {}, &mut progress)?;
            let keep = matches!(team, Team::Learner(Algorithm::ZeroSumQLambda))
                && opponent == OpponentKind::Basic;
            Ok(JobOutput::Curve {
                rounds: out.rounds,
                policy: keep.then(|| Box::new(policy)),
                sim_ns: out.sim_ns,
            })
        }
        Job::RuleVsBasic { seed } => {
            let mut play = |opponent, ours| -> anyhow::Result<RoundResult> {
                let cfg = RoundConfig {
                    vision: VisionModel::PERFECT,
                    ..RoundConfig::new(opponent, args.round_minutes, round_seed(seed, 0))
                };
                Ok(play_round(&cfg, OurTeam::Builtin(ours), &mut progress)?)
            };
            let a = play(OpponentKind::RuleBased, OpponentKind::Basic)?;
            let b = play(OpponentKind::Basic, OpponentKind::RuleBased)?;
            Ok(JobOutput::RuleVsBasic {
                as_them: (a.goals_against, a.goals_for),
                as_us: (b.goals_for, b.goals_against),
                sim_ns: a.sim_ns + b.sim_ns,
            })
        }
        Job::Table2 { trained: t, seed } => {
            let mut policy = new_policy(Algorithm::ZeroSumQLambda, seed)?;
            if t {
                let from = trained.context("the trained Zero-Sum Q(lambda) tables are missing")?;
                policy.copy_tables_from(from)?;
            }
            let spec = RunSpec {
                opponent: OpponentKind::Basic,
                rounds: args.table2_rounds,
                round_minutes: args.table2_minutes,
                seed: seed + TABLE2_SEED_OFFSET,
                vision: VisionModel::MEASURED,
            };
            let out = play_rounds(&spec, &mut policy, &mut |_, _| {}, &mut progress)?;
            Ok(JobOutput::Table2 {
                rounds: out.rounds,
                sim_ns: out.sim_ns,
            })
        }
    }
}

/// Runs `jobs` on `workers` threads; results in job order.
pub(super) fn run_pool(
    jobs: &[Job],
    args: &ExperimentArgs,
    trained: &BTreeMap<u64, FormationPolicy>,
    bar: &mut ProgressBar,
    done_ns: &AtomicU64,
    label: &str,
) -> anyhow::Result<Vec<JobOutput>> {
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<anyhow::Result<JobOutput>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..args.workers.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= jobs.len() {
                    break;
                }
                let t = match jobs[i] {
                    Job::Table2 { seed, .. } => trained.get(&seed),
                    _ => None,
                };
                let r = run_job(jobs[i], args, t, done_ns);
                if let Ok(mut v) = results.lock() {
                    v[i] = Some(r);
                }
                finished.fetch_add(1, Ordering::Relaxed);
            });
        }
        while finished.load(Ordering::Relaxed) < jobs.len() {
            std::thread::sleep(std::time::Duration::from_millis(200));
            bar.update(
                done_ns.load(Ordering::Relaxed),
                &format!(
                    "{label}: {}/{} jobs",
                    finished.load(Ordering::Relaxed),
                    jobs.len()
                ),
            );
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker panicked"))?;
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(anyhow::anyhow!("a job did not run"))))
        .collect()
}
