//! `soccer experiment`: the paper's experiments (§5.2, Fig. 9–11; §5.4, Table 2), done over
//! several seeds with confidence intervals.
//!
//! Jobs, all independent and each deterministic given its seed (so the number of worker
//! threads changes only how long it takes):
//! * **learning curves**: each of Q(λ), minimax-Q and Zero-Sum Q(λ), and the untrained fixed
//!   team (Normal formation, middle defender, no learning) for comparison, against `basic`
//!   (the Lingo stand-in) and `rule-based` (the paper's "hand code C"), for `--rounds`
//!   rounds of `--round-minutes`, one run per seed. Seed `k` plays the same world seeds
//!   (`round_seed(k, r)`) for every team, so differences between teams are paired;
//! * **Table 2**: per seed, an untrained Zero-Sum Q(λ) team (fresh tables, learning during
//!   the games) and the trained one (the tables of its learning-curve run against `basic`,
//!   still learning) each play `--table2-rounds` rounds of `--table2-minutes` against
//!   `basic`, on the same world seeds (not used in training);
//! * **rule-based vs basic**: per seed, one round with `rule-based` as the opponent of a
//!   `basic` team on our side and one with the sides swapped (the physics is not quite
//!   symmetric between the two teams; swapping cancels that).
//!
//! Statistics: a seed's per-round mean is one sample; means over seeds with 95 % intervals
//! from Student's t (K − 1 degrees of freedom). Trends are least-squares slopes per seed,
//! then averaged the same way. Writes `DIR/report.md`, the figures as SVG, the per-job
//! scores under `DIR/scores/`, and `DIR/summary.json`.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{bail, Context as _};
use field_sim::opponents::OpponentKind;
use strategy::learned::FormationPolicy;

use crate::headless::RoundResult;
use crate::train::{scores_csv, ProgressBar};

mod figures;
mod jobs;
mod report;
mod series;

pub use jobs::Team;
use jobs::{run_pool, Job, JobOutput};
use series::Series2;

/// Arguments of `soccer experiment`.
#[derive(Debug, Clone)]
pub struct ExperimentArgs {
    /// Rounds of each learning curve.
    pub rounds: u32,
    /// Seeds (independent repetitions).
    pub seeds: u32,
    /// Match clock per round of the learning curves.
    pub round_minutes: f64,
    /// Rounds of each Table 2 team.
    pub table2_rounds: u32,
    /// Match clock per Table 2 round.
    pub table2_minutes: f64,
    /// Worker threads.
    pub workers: usize,
    /// Output folder.
    pub out: PathBuf,
}

impl Default for ExperimentArgs {
    fn default() -> Self {
        ExperimentArgs {
            rounds: 50,
            seeds: 10,
            round_minutes: 10.0,
            table2_rounds: 10,
            table2_minutes: 5.0,
            workers: 2,
            out: PathBuf::from("out/experiment"),
        }
    }
}

/// Goals (rule-based, basic) with rule-based as the opponent, then on our side.
type RuleVsBasicScore = ((u32, u32), (u32, u32));

const OPPONENTS: [OpponentKind; 2] = [OpponentKind::Basic, OpponentKind::RuleBased];
/// Seeds of the Table 2 games are offset from the training seeds by this.
const TABLE2_SEED_OFFSET: u64 = 1_000_000;

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    runtime::report::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// What the two phases of jobs gave, for the figures and the report.
#[derive(Clone, Copy)]
struct Results<'a> {
    /// The seeds, in order.
    seeds: &'a [u64],
    /// Learning curves by (team, opponent index in [`OPPONENTS`]).
    curves: &'a BTreeMap<(Team, u8), Series2>,
    /// Table 2: per seed, the untrained team's rounds (0) and the trained one's (1).
    t2: &'a [Vec<Vec<RoundResult>>; 2],
    /// Rule-based vs basic, per seed.
    rvb: &'a [RuleVsBasicScore],
    /// Simulated time of all jobs.
    sim_ns: u64,
    /// Wall-clock time of all jobs.
    wall_s: f64,
}

/// Runs `soccer experiment`; returns the summary written.
pub fn experiment(args: &ExperimentArgs) -> anyhow::Result<serde_json::Value> {
    if args.rounds < 2 || args.seeds < 2 {
        bail!("--rounds and --seeds must be at least 2 (a trend and an interval need two)");
    }
    for (name, m) in [
        ("--round-minutes", args.round_minutes),
        ("--table2-minutes", args.table2_minutes),
    ] {
        if !(m.is_finite() && m > 0.0 && m <= 1440.0) {
            bail!("{name} {m}: expected a number in (0, 1440]");
        }
    }
    let out = &args.out;
    std::fs::create_dir_all(out.join("scores"))
        .with_context(|| format!("creating {}", out.display()))?;
    let started = Instant::now();
    let seeds: Vec<u64> = (1..=args.seeds as u64).collect();

    // Phase 1: learning curves and rule-based vs basic.
    let mut jobs = Vec::new();
    for &seed in &seeds {
        for opponent in OPPONENTS {
            for team in Team::ALL {
                jobs.push(Job::Curve {
                    team,
                    opponent,
                    seed,
                });
            }
        }
        jobs.push(Job::RuleVsBasic { seed });
    }
    let table2_jobs: Vec<Job> = seeds
        .iter()
        .flat_map(|&seed| {
            [
                Job::Table2 {
                    trained: false,
                    seed,
                },
                Job::Table2 {
                    trained: true,
                    seed,
                },
            ]
        })
        .collect();
    let curve_ns = args.rounds as f64 * args.round_minutes * 60e9;
    let expected = (jobs.len() as f64 * curve_ns
        + table2_jobs.len() as f64 * args.table2_rounds as f64 * args.table2_minutes * 60e9)
        * 1.05;
    let mut bar = ProgressBar::new("experiment", expected as u64);
    let done_ns = AtomicU64::new(0);
    let none = BTreeMap::new();
    let results = run_pool(&jobs, args, &none, &mut bar, &done_ns, "curves")?;

    let mut curves: BTreeMap<(Team, u8), Series2> = BTreeMap::new();
    let mut trained: BTreeMap<u64, FormationPolicy> = BTreeMap::new();
    let mut rvb: Vec<RuleVsBasicScore> = Vec::new();
    let mut sim_ns = 0u64;
    for (job, res) in jobs.iter().zip(results) {
        match (job, res) {
            (
                Job::Curve {
                    team,
                    opponent,
                    seed,
                },
                JobOutput::Curve {
                    rounds,
                    policy,
                    sim_ns: t,
                },
            ) => {
                sim_ns += t;
                write(
                    &out.join("scores").join(format!(
                        "{}-{}-seed{seed}.csv",
                        team.name(),
                        opponent.name()
                    )),
                    scores_csv(&rounds).as_bytes(),
                )?;
                let key = (*team, opp_index(*opponent));
                curves.entry(key).or_default().rounds.push(rounds);
                if let Some(p) = policy {
                    trained.insert(*seed, *p);
                }
            }
            (
                Job::RuleVsBasic { .. },
                JobOutput::RuleVsBasic {
                    as_them,
                    as_us,
                    sim_ns: t,
                },
            ) => {
                sim_ns += t;
                rvb.push((as_them, as_us));
            }
            _ => bail!("a job returned the wrong kind of result"),
        }
    }
    if let Some(p) = trained.get(&seeds[0]) {
        p.save(out, "policy-zsq-basic-seed1")
            .with_context(|| format!("saving the policy in {}", out.display()))?;
    }

    // Phase 2: Table 2.
    let results = run_pool(&table2_jobs, args, &trained, &mut bar, &done_ns, "table 2")?;
    let mut t2: [Vec<Vec<RoundResult>>; 2] = [Vec::new(), Vec::new()];
    for (job, res) in table2_jobs.iter().zip(results) {
        match (job, res) {
            (Job::Table2 { trained: t, seed }, JobOutput::Table2 { rounds, sim_ns: n }) => {
                sim_ns += n;
                write(
                    &out.join("scores").join(format!(
                        "table2-{}-seed{seed}.csv",
                        if *t { "trained" } else { "untrained" }
                    )),
                    scores_csv(&rounds).as_bytes(),
                )?;
                t2[*t as usize].push(rounds);
            }
            _ => bail!("a job returned the wrong kind of result"),
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    bar.finish(done_ns.load(Ordering::Relaxed), "done");

    let figures = figures::write_figures(out, &curves)?;
    let results = Results {
        seeds: &seeds,
        curves: &curves,
        t2: &t2,
        rvb: &rvb,
        sim_ns,
        wall_s,
    };
    report::write_report(args, &results, figures)
}

fn opp_index(o: OpponentKind) -> u8 {
    OPPONENTS.iter().position(|k| *k == o).unwrap_or(0) as u8
}

/// `soccer experiment` from the command line; returns the exit code.
pub fn experiment_command(args: ExperimentArgs) -> i32 {
    match experiment(&args) {
        Ok(s) => {
            println!(
                "experiment: {:.0} simulated hours at {:.0}x; report in {}",
                s["sim_seconds"].as_f64().unwrap_or(0.0) / 3600.0,
                s["sim_speedup"].as_f64().unwrap_or(0.0),
                args.out.join("report.md").display()
            );
            0
        }
        Err(e) => {
            log::error!("{e:#}");
            1
        }
    }
}
