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
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context as _};
use field_sim::opponents::OpponentKind;
use strategy::learned::{Algo, FormationPolicy, LearnParams, ENCODING_ID};

use crate::headless::{play_round, round_seed, OurTeam, RoundConfig, RoundResult, VisionModel};
use charts::line::{self as plot, Band, Chart, Series, PALETTE};

use crate::stats::mean_ci95;
use crate::train::{fixed_policy, new_policy, play_rounds, scores_csv, ProgressBar, RunSpec};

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

/// A team of our side in the experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Team {
    /// Normal formation, middle defender, no learning.
    Fixed,
    /// Learning with this rule.
    Learner(AlgoKey),
}

/// [`Algo`] with an order, for maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum AlgoKey {
    /// Q(λ).
    QLambda,
    /// minimax-Q.
    MinimaxQ,
    /// Zero-Sum Q(λ).
    Zsq,
}

impl AlgoKey {
    fn algo(self) -> Algo {
        match self {
            AlgoKey::QLambda => Algo::QLambda,
            AlgoKey::MinimaxQ => Algo::MinimaxQ,
            AlgoKey::Zsq => Algo::Zsq,
        }
    }
}

impl Team {
    /// The teams, in report order.
    pub const ALL: [Team; 4] = [
        Team::Learner(AlgoKey::QLambda),
        Team::Learner(AlgoKey::MinimaxQ),
        Team::Learner(AlgoKey::Zsq),
        Team::Fixed,
    ];

    /// Short name (file names).
    pub fn name(self) -> &'static str {
        match self {
            Team::Fixed => "fixed",
            Team::Learner(a) => a.algo().name(),
        }
    }

    /// Name in the report.
    pub fn label(self) -> &'static str {
        match self {
            Team::Fixed => "untrained fixed (Normal / Middle, no learning)",
            Team::Learner(a) => a.algo().paper_name(),
        }
    }

    fn color(self) -> &'static str {
        match self {
            Team::Learner(AlgoKey::QLambda) => PALETTE[0],
            Team::Learner(AlgoKey::MinimaxQ) => PALETTE[2],
            Team::Learner(AlgoKey::Zsq) => PALETTE[1],
            Team::Fixed => "#7f7f7f",
        }
    }
}

const OPPONENTS: [OpponentKind; 2] = [OpponentKind::Basic, OpponentKind::RuleBased];
/// Seeds of the Table 2 games are offset from the training seeds by this.
const TABLE2_SEED_OFFSET: u64 = 1_000_000;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Job {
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

enum JobOutput {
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
                Team::Learner(a) => new_policy(a.algo(), seed)?,
            };
            let spec = RunSpec {
                opponent,
                rounds: args.rounds,
                round_minutes: args.round_minutes,
                seed,
                vision: VisionModel::MEASURED,
            };
            let out = play_rounds(&spec, &mut policy, &mut |_, _| {}, &mut progress)?;
            let keep =
                matches!(team, Team::Learner(AlgoKey::Zsq)) && opponent == OpponentKind::Basic;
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
            let mut policy = new_policy(Algo::Zsq, seed)?;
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
fn run_pool(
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

/// Per-seed samples of one (team, opponent) series.
#[derive(Debug, Clone, Default)]
struct Series2 {
    /// seeds × rounds.
    rounds: Vec<Vec<RoundResult>>,
}

impl Series2 {
    fn per_seed(&self, f: impl Fn(&[RoundResult]) -> f64) -> Vec<f64> {
        self.rounds.iter().map(|r| f(r)).collect()
    }
    fn mean_of(&self, g: impl Fn(&RoundResult) -> f64 + Copy) -> Vec<f64> {
        self.per_seed(|r| r.iter().map(g).sum::<f64>() / r.len().max(1) as f64)
    }
    fn slope_of(&self, g: impl Fn(&RoundResult) -> f64 + Copy) -> Vec<f64> {
        self.per_seed(|r| {
            let pts: Vec<(f64, f64)> = r
                .iter()
                .enumerate()
                .map(|(i, x)| ((i + 1) as f64, g(x)))
                .collect();
            plot::linear_fit(&pts).map_or(f64::NAN, |(m, _)| m)
        })
        .into_iter()
        .filter(|v| v.is_finite())
        .collect()
    }
    fn window_mean(
        &self,
        from: usize,
        to: usize,
        g: impl Fn(&RoundResult) -> f64 + Copy,
    ) -> Vec<f64> {
        self.per_seed(|r| {
            let w = &r[from.min(r.len())..to.min(r.len())];
            w.iter().map(g).sum::<f64>() / w.len().max(1) as f64
        })
    }
    /// Per round: mean over seeds and its CI half-width.
    fn curve(&self, g: impl Fn(&RoundResult) -> f64 + Copy) -> Vec<(f64, f64, f64)> {
        let n = self.rounds.iter().map(|r| r.len()).min().unwrap_or(0);
        (0..n)
            .map(|i| {
                let v: Vec<f64> = self.rounds.iter().map(|r| g(&r[i])).collect();
                let (m, h) = mean_ci95(&v);
                ((i + 1) as f64, m, h)
            })
            .collect()
    }
}

fn gf(r: &RoundResult) -> f64 {
    r.goals_for as f64
}
fn ga(r: &RoundResult) -> f64 {
    r.goals_against as f64
}
fn gd(r: &RoundResult) -> f64 {
    r.goals_for as f64 - r.goals_against as f64
}

fn ci(values: &[f64]) -> String {
    let (m, h) = mean_ci95(values);
    if h.is_finite() {
        format!("{m:+.2} ± {h:.2}")
    } else {
        format!("{m:+.2}")
    }
}

fn ci_plain(values: &[f64]) -> String {
    let (m, h) = mean_ci95(values);
    if h.is_finite() {
        format!("{m:.2} ± {h:.2}")
    } else {
        format!("{m:.2}")
    }
}

/// Whether the 95 % interval of `values` lies above 0, below 0, or contains it.
fn sign_of(values: &[f64]) -> i32 {
    let (m, h) = mean_ci95(values);
    if !h.is_finite() {
        return 0;
    }
    if m - h > 0.0 {
        1
    } else if m + h < 0.0 {
        -1
    } else {
        0
    }
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    runtime::report::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

fn curve_figure(title: &str, s: &Series2, color: &'static str) -> Chart {
    let f = s.curve(gf);
    let a = s.curve(ga);
    let pts = |c: &[(f64, f64, f64)]| c.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>();
    // Goals cannot be negative: the symmetric t interval is drawn clipped at 0 (so the axis
    // starts at 0 and the band does not suggest negative scores).
    let band = |c: &[(f64, f64, f64)], color| Band {
        points: c
            .iter()
            .filter(|p| p.2.is_finite())
            .map(|p| (p.0, (p.1 - p.2).max(0.0), p.1 + p.2))
            .collect(),
        color,
    };
    let (pf, pa) = (pts(&f), pts(&a));
    let mut series = vec![
        Series::line("goals for (mean over seeds)", pf.clone(), color),
        Series::line("goals against (mean over seeds)", pa.clone(), "#444444"),
    ];
    series.extend(Series::regression_of("for", &pf, color));
    series.extend(Series::regression_of("against", &pa, "#444444"));
    Chart {
        title: title.to_string(),
        x_label: "round".into(),
        y_label: "goals per round".into(),
        series,
        bands: vec![band(&f, color), band(&a, "#444444")],
        y_from_zero: true,
    }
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

    // Figures.
    let mut figures = Vec::new();
    for (oi, opponent) in OPPONENTS.iter().enumerate() {
        let fig = if oi == 0 { "fig9" } else { "fig11" };
        for (k, team) in Team::ALL.iter().enumerate() {
            let Some(s) = curves.get(&(*team, oi as u8)) else {
                continue;
            };
            let name = format!(
                "{fig}{}_{}_vs_{}.svg",
                (b'a' + k as u8) as char,
                team.name(),
                opponent.name()
            );
            let title = format!(
                "{} vs {opponent}: goals per round, mean of {} seeds, 95% band (clipped at 0)",
                team.label(),
                s.rounds.len()
            );
            write(
                &out.join(&name),
                plot::render(&curve_figure(&title, s, team.color())).as_bytes(),
            )?;
            figures.push(name);
        }
        // Fig. 10 style: the trend lines together (goal difference).
        let mut series = Vec::new();
        for team in Team::ALL {
            if let Some(s) = curves.get(&(team, oi as u8)) {
                let pts: Vec<(f64, f64)> = s.curve(gd).iter().map(|p| (p.0, p.1)).collect();
                series.extend(Series::regression_of(team.name(), &pts, team.color()));
                series.push(Series {
                    width: 0.8,
                    ..Series::line(
                        format!("{} goal difference", team.name()),
                        pts,
                        team.color(),
                    )
                });
            }
        }
        let name = format!(
            "{}_trends_vs_{}.svg",
            if oi == 0 { "fig10" } else { "fig11e" },
            opponent.name()
        );
        let chart = Chart {
            title: format!(
                "Goal difference per round vs {opponent} (mean over seeds) and trend lines"
            ),
            x_label: "round".into(),
            y_label: "goals for − goals against".into(),
            series,
            bands: Vec::new(),
            y_from_zero: true,
        };
        write(&out.join(&name), plot::render(&chart).as_bytes())?;
        figures.push(name);
    }

    // The report.
    let mut md = String::new();
    let k = seeds.len();
    let _ = writeln!(md, "# The paper's experiments, headless\n");
    let _ = writeln!(
        md,
        "Generated by `soccer experiment --rounds {} --seeds {} --round-minutes {} --table2-rounds {} --table2-minutes {} --workers {}`. \
         {:.0} simulated hours in {:.0} min of wall-clock time ({:.0}× real time over {} worker threads).\n",
        args.rounds,
        args.seeds,
        args.round_minutes,
        args.table2_rounds,
        args.table2_minutes,
        args.workers,
        sim_ns as f64 * 1e-9 / 3600.0,
        wall_s / 60.0,
        sim_ns as f64 * 1e-9 / wall_s.max(1e-9),
        args.workers
    );
    let _ = writeln!(
        md,
        "Setup: 5-vs-5 on the 2.20 × 1.80 m field, the live stack's physics at its 1 ms step, strategy at 60 Hz, vision = ground truth + \
         Gaussian noise (p99 as measured) delivered 10 ms late, control's speed and acceleration limits. Encoding `{ENCODING_ID}`; \
         the same hyperparameters for the three rules (α = {}, γ = {}, λ = {}, ε = {}). A round is {} min of match clock. \
         Every number below is a mean over {k} seeds with its 95 % confidence interval (Student's t); one seed is one sample \
         (its per-round mean, or its least-squares slope over rounds). All teams of a seed play the same world seeds.\n",
        LearnParams::default().alpha,
        LearnParams::default().gamma,
        LearnParams::default().lambda,
        LearnParams::default().epsilon,
        args.round_minutes,
    );

    let mut summary_series = serde_json::Map::new();
    let early = (args.rounds as usize / 5).max(1);
    for (oi, opponent) in OPPONENTS.iter().enumerate() {
        let fig = if oi == 0 {
            "Fig. 9–10 (vs Lingo)"
        } else {
            "Fig. 11 (vs hand code C)"
        };
        let _ = writeln!(md, "## Against `{opponent}` — the paper's {fig}\n");
        let _ = writeln!(
            md,
            "| team | goals for / round | goals against / round | goal difference / round | GD, first {early} rounds | GD, last {early} rounds | GD trend / round | goals-for trend / round |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
        let n = args.rounds as usize;
        for team in Team::ALL {
            let Some(s) = curves.get(&(team, oi as u8)) else {
                continue;
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                team.label(),
                ci_plain(&s.mean_of(gf)),
                ci_plain(&s.mean_of(ga)),
                ci(&s.mean_of(gd)),
                ci(&s.window_mean(0, early, gd)),
                ci(&s.window_mean(n - early, n, gd)),
                ci(&s.slope_of(gd)),
                ci(&s.slope_of(gf)),
            );
            summary_series.insert(
                format!("{}-vs-{}", team.name(), opponent.name()),
                serde_json::json!({
                    "goals_for_per_round": mean_ci95(&s.mean_of(gf)),
                    "goals_against_per_round": mean_ci95(&s.mean_of(ga)),
                    "goal_difference_per_round": mean_ci95(&s.mean_of(gd)),
                    "goal_difference_trend_per_round": mean_ci95(&s.slope_of(gd)),
                    "goals_for_trend_per_round": mean_ci95(&s.slope_of(gf)),
                }),
            );
        }
        // Paired differences between teams (same world seeds).
        let _ = writeln!(md, "\nPaired differences of the goal difference per round (same seeds; positive: the first is better):\n");
        let _ = writeln!(
            md,
            "| comparison | Δ goal difference / round | Δ goals against / round |"
        );
        let _ = writeln!(md, "|---|---|---|");
        let zsq = Team::Learner(AlgoKey::Zsq);
        for other in [
            Team::Learner(AlgoKey::QLambda),
            Team::Learner(AlgoKey::MinimaxQ),
            Team::Fixed,
        ] {
            if let (Some(a), Some(b)) =
                (curves.get(&(zsq, oi as u8)), curves.get(&(other, oi as u8)))
            {
                let d: Vec<f64> = a
                    .mean_of(gd)
                    .iter()
                    .zip(b.mean_of(gd))
                    .map(|(x, y)| x - y)
                    .collect();
                let dga: Vec<f64> = a
                    .mean_of(ga)
                    .iter()
                    .zip(b.mean_of(ga))
                    .map(|(x, y)| x - y)
                    .collect();
                let _ = writeln!(
                    md,
                    "| {} − {} | {} | {} |",
                    zsq.name(),
                    other.name(),
                    ci(&d),
                    ci(&dga)
                );
            }
        }
        let _ = writeln!(md);
        for (kk, team) in Team::ALL.iter().enumerate() {
            let f = if oi == 0 { "fig9" } else { "fig11" };
            let _ = writeln!(
                md,
                "![{} vs {opponent}]({f}{}_{}_vs_{}.svg)",
                team.label(),
                (b'a' + kk as u8) as char,
                team.name(),
                opponent.name()
            );
        }
        let _ = writeln!(
            md,
            "![trend lines vs {opponent}]({}_trends_vs_{}.svg)\n",
            if oi == 0 { "fig10" } else { "fig11e" },
            opponent.name()
        );
    }

    // Table 2.
    let _ = writeln!(
        md,
        "## Trained vs untrained Zero-Sum Q(λ) against `basic` — the paper's Table 2\n"
    );
    let _ = writeln!(
        md,
        "Each team plays {} rounds of {} min per seed on the same (unseen) world seeds; the untrained team starts from zero tables, the trained one from \
         the tables of its {}-round learning curve against `basic`; both keep learning, as in the paper.\n",
        args.table2_rounds, args.table2_minutes, args.rounds
    );
    let per = |v: &[Vec<RoundResult>], g: fn(&RoundResult) -> f64| -> Vec<f64> {
        v.iter()
            .map(|r| r.iter().map(g).sum::<f64>() / r.len().max(1) as f64)
            .collect()
    };
    let tot = |v: &[Vec<RoundResult>], g: fn(&RoundResult) -> f64| -> f64 {
        v.iter().flatten().map(g).sum()
    };
    let _ = writeln!(md, "| team | total score (all seeds) | goals for / round | goals against / round | goal difference / round |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for (i, name) in ["untrained", "trained"].iter().enumerate() {
        let _ = writeln!(
            md,
            "| {name} | {:.0} : {:.0} | {} | {} | {} |",
            tot(&t2[i], gf),
            tot(&t2[i], ga),
            ci_plain(&per(&t2[i], gf)),
            ci_plain(&per(&t2[i], ga)),
            ci(&per(&t2[i], gd)),
        );
    }
    let d_gd: Vec<f64> = per(&t2[1], gd)
        .iter()
        .zip(per(&t2[0], gd))
        .map(|(a, b)| a - b)
        .collect();
    let d_ga: Vec<f64> = per(&t2[1], ga)
        .iter()
        .zip(per(&t2[0], ga))
        .map(|(a, b)| a - b)
        .collect();
    let _ = writeln!(
        md,
        "\nTrained − untrained, paired by seed: goal difference per round {}, goals against per round {}. \
         The paper (10 real games of about 5 min, one run): untrained 22 : 21, trained 25 : 5.\n",
        ci(&d_gd),
        ci(&d_ga)
    );

    // Rule-based vs basic.
    let rvb_gd: Vec<f64> = rvb
        .iter()
        .map(|(t, u)| ((t.0 as f64 - t.1 as f64) + (u.0 as f64 - u.1 as f64)) / 2.0)
        .collect();
    let them: Vec<f64> = rvb.iter().map(|(t, _)| t.0 as f64 - t.1 as f64).collect();
    let us: Vec<f64> = rvb.iter().map(|(_, u)| u.0 as f64 - u.1 as f64).collect();
    let sum = |f: fn(&RuleVsBasicScore) -> u32| rvb.iter().map(f).sum::<u32>();
    let _ = writeln!(
        md,
        "## `rule-based` vs `basic` (the paper: the rule-based strategy had beaten Lingo)\n"
    );
    let _ = writeln!(
        md,
        "Per seed one {} min round with `rule-based` as the opponent of a `basic` team on our side, and one with the sides swapped \
         (both see the ground truth without delay). Goals rule-based : basic — as the opponent {} : {}, on our side {} : {}. \
         Goal difference (rule-based − basic) per round: {} (as the opponent {}, on our side {}).\n",
        args.round_minutes,
        sum(|r| r.0 .0),
        sum(|r| r.0 .1),
        sum(|r| r.1 .0),
        sum(|r| r.1 .1),
        ci(&rvb_gd),
        ci(&them),
        ci(&us),
    );

    // Honest comparison with the paper.
    let _ = writeln!(md, "## Against the paper\n");
    let _ = writeln!(
        md,
        "\"Better\" or \"worse\" means that the 95 % interval of the paired difference of the goal \
         difference per round lies above or below 0; \"not distinguishable\" means that it contains 0.\n"
    );
    let zsq = Team::Learner(AlgoKey::Zsq);
    for (oi, opponent) in OPPONENTS.iter().enumerate() {
        let get = |t: Team| curves.get(&(t, oi as u8));
        if let (Some(z), Some(q), Some(m), Some(f)) = (
            get(zsq),
            get(Team::Learner(AlgoKey::QLambda)),
            get(Team::Learner(AlgoKey::MinimaxQ)),
            get(Team::Fixed),
        ) {
            let diff = |a: &Series2, b: &Series2| -> Vec<f64> {
                a.mean_of(gd)
                    .iter()
                    .zip(b.mean_of(gd))
                    .map(|(x, y)| x - y)
                    .collect()
            };
            let verdict = |v: &[f64]| match sign_of(v) {
                1 => "better than",
                -1 => "worse than",
                _ => "not distinguishable from",
            };
            let trend = sign_of(&z.slope_of(gf));
            let _ = writeln!(
                md,
                "* vs `{opponent}`: Zero-Sum Q(λ) is {} Q(λ), {} minimax-Q, and {} the untrained fixed team. \
                 Its goals-for trend is {} ({} per round){}.",
                verdict(&diff(z, q)),
                verdict(&diff(z, m)),
                verdict(&diff(z, f)),
                match trend {
                    1 => "rising",
                    -1 => "falling",
                    _ => "flat within the interval",
                },
                ci(&z.slope_of(gf)),
                if oi == 0 {
                    " — the paper's Fig. 9–10 show scores rising and the proposed method ahead of both baselines by 16–18 points"
                } else {
                    " — the paper's Fig. 11 shows the opponent's score falling most with the proposed method"
                }
            );
        }
    }
    let _ = writeln!(
        md,
        "* Table 2: trained − untrained goal difference per round {} (the paper: +19 goals of difference over 10 games).",
        ci(&d_gd)
    );
    let _ = writeln!(
        md,
        "* Where this setup differs from the paper's: the simulator (not FIRA's), `basic` and `rule-based` (Lingo and hand code C are \
         not public), rounds in match-clock minutes, the hyperparameters (the paper gives none), and the choices the paper leaves open \
         (see the README: grid, speed threshold, unit of the rings, ties, step and reward timing). The learners only choose the helpers' \
         formation and the defender's position; the attacker, the goalie and every behaviour are the same for all four teams.\n"
    );
    let _ = writeln!(
        md,
        "Per-job scores are in `scores/` (`round,goals_for,goals_against`)."
    );
    write(&out.join("report.md"), md.as_bytes())?;

    let summary = serde_json::json!({
        "command": "experiment",
        "rounds": args.rounds,
        "seeds": args.seeds,
        "round_minutes": args.round_minutes,
        "table2_rounds": args.table2_rounds,
        "table2_minutes": args.table2_minutes,
        "workers": args.workers,
        "encoding": ENCODING_ID,
        "sim_seconds": sim_ns as f64 * 1e-9,
        "wall_seconds": wall_s,
        "sim_speedup": sim_ns as f64 * 1e-9 / wall_s.max(1e-9),
        "series": summary_series,
        "table2": {
            "untrained_goal_difference_per_round": mean_ci95(&per(&t2[0], gd)),
            "trained_goal_difference_per_round": mean_ci95(&per(&t2[1], gd)),
            "trained_minus_untrained": mean_ci95(&d_gd),
            "trained_minus_untrained_goals_against": mean_ci95(&d_ga),
        },
        "rule_based_vs_basic_goal_difference_per_round": mean_ci95(&rvb_gd),
        "figures": figures,
    });
    runtime::report::write_json_atomic(&out.join("summary.json"), &summary)
        .with_context(|| format!("writing {}", out.join("summary.json").display()))?;
    Ok(summary)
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
            eprintln!("error: {e:#}");
            1
        }
    }
}
