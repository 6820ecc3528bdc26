//! From the jobs' results to the numbers of the report: the 9-choice table per opponent,
//! the learning curves on the evaluation seeds, and the declared family of comparisons.

use std::collections::BTreeMap;

use anyhow::{bail, Context as _};
use field_sim::opponents::OpponentKind;
use serde_json::{json, Value};
use strategy::learned::{Algorithm, Choice};

use super::jobs::Job;
use super::{Plan, LEARNERS};
use crate::choices::{all_choices, choice_arg_name, choice_index, choice_name, DEFAULT_INDEX};
use crate::stats::{holm, mean_ci95, paired};

/// The family-wise error rate.
pub const ALPHA: f64 = 0.05;

/// One comparison of the family: a mean difference over the evaluation seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Comparison {
    /// A learner's last frozen policy against normal / middle.
    LearnerVsDefault(OpponentKind, Algorithm),
    /// The declared best fixed choice against normal / middle.
    BestVsDefault(OpponentKind, Choice),
    /// Table 2: Zero-Sum Q(λ) trained (last checkpoint) against untrained (round 0).
    Table2(OpponentKind),
    /// Zero-Sum Q(λ)'s last frozen policy against another learner's.
    Learners(OpponentKind, Algorithm),
    /// `rule-based` against `basic`, both sides played.
    RuleVsBasic,
}

impl Comparison {
    pub(super) fn name(&self) -> String {
        match self {
            Comparison::LearnerVsDefault(o, a) => {
                format!(
                    "vs {}: {} (frozen, greedy, last checkpoint) - normal / middle",
                    o.name(),
                    a.name()
                )
            }
            Comparison::BestVsDefault(o, c) => {
                format!(
                    "vs {}: {} (declared best fixed) - normal / middle",
                    o.name(),
                    choice_name(*c)
                )
            }
            Comparison::Table2(o) => {
                format!(
                    "vs {}: Table 2, zsq trained (last checkpoint) - untrained (round 0)",
                    o.name()
                )
            }
            Comparison::Learners(o, a) => {
                format!("vs {}: zsq - {} (last checkpoints)", o.name(), a.name())
            }
            Comparison::RuleVsBasic => {
                "rule-based - basic (goals per round, both sides)".to_string()
            }
        }
    }
}

/// The family, in the order of the report.
pub(super) fn family(plan: &Plan) -> Vec<Comparison> {
    let mut f = Vec::new();
    for &o in &plan.opponents {
        for a in LEARNERS {
            f.push(Comparison::LearnerVsDefault(o, a));
        }
        if let Some(c) = plan.best_fixed(o) {
            f.push(Comparison::BestVsDefault(o, c));
        }
        f.push(Comparison::Table2(o));
        for a in &LEARNERS[1..] {
            f.push(Comparison::Learners(o, *a));
        }
    }
    f.push(Comparison::RuleVsBasic);
    f
}

/// The jobs' results, indexed.
pub(super) struct Data {
    /// (opponent, choice index in [`all_choices`]) → goal difference per round per
    /// evaluation seed.
    pub fixed: BTreeMap<(usize, usize), Vec<f64>>,
    /// (opponent, learner index in [`LEARNERS`]) → per training seed → per checkpoint → per
    /// evaluation seed.
    pub learn: BTreeMap<(usize, usize), Vec<Vec<Vec<f64>>>>,
    /// (opponent, learner) → per training seed → per round: goals for − against while
    /// training (learning and exploring).
    pub training: BTreeMap<(usize, usize), Vec<Vec<f64>>>,
    /// Per evaluation seed: [[rule-based, basic] with rule-based as the opponent, the same
    /// with it on our side].
    pub rvb: Vec<[[u32; 2]; 2]>,
    /// Simulated time of every job.
    pub sim_ns: u64,
}

fn floats(v: &Value, what: &str, n: usize) -> anyhow::Result<Vec<f64>> {
    let a = v
        .as_array()
        .with_context(|| format!("{what}: not a list"))?;
    if a.len() != n {
        bail!("{what}: {} values, {n} expected", a.len());
    }
    a.iter()
        .map(|x| x.as_f64().with_context(|| format!("{what}: not a number")))
        .collect()
}

impl Data {
    pub(super) fn new(plan: &Plan, jobs: &[Job], results: &[Value]) -> anyhow::Result<Data> {
        let e = plan.evaluation_seeds.len();
        let opp = |o: &OpponentKind| plan.opponents.iter().position(|k| k == o).unwrap_or(0);
        let mut d = Data {
            fixed: BTreeMap::new(),
            learn: BTreeMap::new(),
            training: BTreeMap::new(),
            rvb: Vec::new(),
            sim_ns: 0,
        };
        for (job, r) in jobs.iter().zip(results) {
            let what = job.name();
            d.sim_ns += r["sim_ns"]
                .as_u64()
                .with_context(|| format!("{what}: sim_ns"))?;
            match job {
                Job::Fixed { opponent, choice } => {
                    let c = choice_index(*choice);
                    d.fixed
                        .insert((opp(opponent), c), floats(&r["per_eval_seed"], &what, e)?);
                }
                Job::Learn { opponent, algo, .. } => {
                    let a = LEARNERS.iter().position(|x| x == algo).unwrap_or(0);
                    let evals = r["eval"]
                        .as_array()
                        .with_context(|| format!("{what}: eval"))?;
                    if evals.len() != plan.checkpoints.len() {
                        bail!(
                            "{what}: {} checkpoints, {} expected",
                            evals.len(),
                            plan.checkpoints.len()
                        );
                    }
                    let evals = evals
                        .iter()
                        .map(|c| floats(c, &what, e))
                        .collect::<anyhow::Result<Vec<_>>>()?;
                    d.learn.entry((opp(opponent), a)).or_default().push(evals);
                    let training = r["training"]
                        .as_array()
                        .with_context(|| format!("{what}: training"))?;
                    let diffs = training
                        .iter()
                        .map(|g| Some(g[0].as_f64()? - g[1].as_f64()?))
                        .collect::<Option<Vec<f64>>>()
                        .with_context(|| format!("{what}: training scores"))?;
                    d.training
                        .entry((opp(opponent), a))
                        .or_default()
                        .push(diffs);
                }
                Job::RuleVsBasic => {
                    let per = r["per_eval_seed"]
                        .as_array()
                        .with_context(|| format!("{what}: per_eval_seed"))?;
                    for s in per {
                        let g = |k: usize, i: usize| s[k][i].as_u64().unwrap_or(0) as u32;
                        d.rvb.push([[g(0, 0), g(0, 1)], [g(1, 0), g(1, 1)]]);
                    }
                    if d.rvb.len() != e {
                        bail!("{what}: {} seeds, {e} expected", d.rvb.len());
                    }
                }
            }
        }
        Ok(d)
    }

    /// A learner's figure per evaluation seed at checkpoint `k`: its mean over the
    /// training seeds.
    pub(super) fn learner_at(&self, o: usize, a: usize, k: usize) -> Vec<f64> {
        let runs = &self.learn[&(o, a)];
        let e = runs[0][k].len();
        (0..e)
            .map(|i| runs.iter().map(|r| r[k][i]).sum::<f64>() / runs.len() as f64)
            .collect()
    }

    /// Per training seed, the mean over the evaluation seeds at checkpoint `k`.
    pub(super) fn per_training_seed(&self, o: usize, a: usize, k: usize) -> Vec<f64> {
        self.learn[&(o, a)]
            .iter()
            .map(|r| r[k].iter().sum::<f64>() / r[k].len() as f64)
            .collect()
    }

    /// Per evaluation seed: rule-based's goals minus basic's per round, the two sides
    /// averaged.
    fn rule_minus_basic(&self, rounds: u32) -> Vec<f64> {
        self.rvb
            .iter()
            .map(|s| {
                let d = |k: usize| s[k][0] as f64 - s[k][1] as f64;
                (d(0) + d(1)) / (2.0 * rounds as f64)
            })
            .collect()
    }

    /// The differences of comparison `c`, per evaluation seed.
    pub(super) fn differences(&self, plan: &Plan, c: &Comparison) -> Vec<f64> {
        let o = |k: &OpponentKind| plan.opponents.iter().position(|x| x == k).unwrap_or(0);
        let a = |k: &Algorithm| LEARNERS.iter().position(|x| x == k).unwrap_or(0);
        let last = plan.checkpoints.len() - 1;
        let default = DEFAULT_INDEX;
        let minus = |x: Vec<f64>, y: &[f64]| x.iter().zip(y).map(|(x, y)| x - y).collect();
        match c {
            Comparison::LearnerVsDefault(k, l) => minus(
                self.learner_at(o(k), a(l), last),
                &self.fixed[&(o(k), default)],
            ),
            Comparison::BestVsDefault(k, choice) => minus(
                self.fixed[&(o(k), choice_index(*choice))].clone(),
                &self.fixed[&(o(k), default)],
            ),
            Comparison::Table2(k) => {
                minus(self.learner_at(o(k), 0, last), &self.learner_at(o(k), 0, 0))
            }
            Comparison::Learners(k, l) => minus(
                self.learner_at(o(k), 0, last),
                &self.learner_at(o(k), a(l), last),
            ),
            Comparison::RuleVsBasic => self.rule_minus_basic(plan.eval_rounds),
        }
    }
}

fn interval(values: &[f64]) -> Value {
    let (m, h) = mean_ci95(values);
    json!({ "mean": m, "ci95": [m - h, m + h] })
}

/// The numbers of the report (`experiment.json`'s `results`).
pub(super) fn results(plan: &Plan, d: &Data) -> Value {
    let fam = family(plan);
    let bonferroni = ALPHA / fam.len() as f64;
    let tests: Vec<_> = fam
        .iter()
        .map(|c| paired(&d.differences(plan, c), bonferroni))
        .collect();
    let adjusted = holm(&tests.iter().map(|t| t.p).collect::<Vec<_>>());
    let comparisons: Vec<Value> = fam
        .iter()
        .zip(&tests)
        .zip(&adjusted)
        .map(|((c, t), p_holm)| {
            json!({
                "comparison": c.name(),
                "mean": t.mean,
                "bonferroni_interval": [t.low, t.high],
                "p": t.p,
                "p_holm": p_holm,
                "significant": *p_holm < ALPHA && (t.low > 0.0 || t.high < 0.0),
            })
        })
        .collect();
    let last = plan.checkpoints.len() - 1;
    let opponents: Vec<Value> = plan
        .opponents
        .iter()
        .enumerate()
        .map(|(oi, o)| {
            let fixed: Vec<Value> = all_choices()
                .iter()
                .enumerate()
                .map(|(ci, c)| {
                    let v = &d.fixed[&(oi, ci)];
                    json!({
                        "choice": choice_arg_name(*c),
                        "goal_diff_per_round": interval(v),
                        "per_eval_seed": v,
                    })
                })
                .collect();
            let mean = |ci: usize| mean_ci95(&d.fixed[&(oi, ci)]).0;
            let post_hoc = (0..9)
                .max_by(|&a, &b| mean(a).total_cmp(&mean(b)))
                .unwrap_or(DEFAULT_INDEX);
            let best = plan.best_fixed(*o).map_or(post_hoc, choice_index);
            let best_mean = mean(best);
            let default_mean = mean(DEFAULT_INDEX);
            let learners: Vec<Value> = LEARNERS
                .iter()
                .enumerate()
                .map(|(ai, a)| {
                    let curve: Vec<Value> = plan
                        .checkpoints
                        .iter()
                        .enumerate()
                        .map(|(k, round)| {
                            let per = d.per_training_seed(oi, ai, k);
                            let (m, h) = mean_ci95(&per);
                            json!({
                                "round": round,
                                "mean": m,
                                "ci95_over_training_seeds": [m - h, m + h],
                                "regret": best_mean - m,
                                "per_training_seed": per,
                            })
                        })
                        .collect();
                    let final_mean = mean_ci95(&d.learner_at(oi, ai, last)).0;
                    let training: Vec<f64> = (0..plan.rounds as usize)
                        .map(|r| {
                            let runs = &d.training[&(oi, ai)];
                            runs.iter().map(|t| t[r]).sum::<f64>() / runs.len() as f64
                        })
                        .collect();
                    json!({
                        "learner": a.name(),
                        "evaluations": curve,
                        "last": interval(&d.learner_at(oi, ai, last)),
                        // Only against a best fixed choice declared before the run: a best
                        // picked from these seeds has a margin that is partly noise.
                        "share_of_best_margin": plan.best_fixed(*o).map(|_| {
                            (final_mean - default_mean) / (best_mean - default_mean)
                        }),
                        "training_goal_diff_per_round": training,
                    })
                })
                .collect();
            json!({
                "opponent": o.name(),
                "fixed": fixed,
                "default": "normal/middle",
                "best_fixed": choice_arg_name(all_choices()[best]),
                "best_fixed_declared": plan.best_fixed(*o).is_some(),
                "best_fixed_post_hoc": choice_arg_name(all_choices()[post_hoc]),
                "learners": learners,
            })
        })
        .collect();
    let rvb: (u32, u32) = d.rvb.iter().fold((0, 0), |(r, b), s| {
        (r + s[0][0] + s[1][0], b + s[0][1] + s[1][1])
    });
    json!({
        "opponents": opponents,
        "comparisons": comparisons,
        "rule_based_vs_basic": {
            "goals": { "rule-based": rvb.0, "basic": rvb.1 },
            "per_round": interval(&d.rule_minus_basic(plan.eval_rounds)),
        },
        "sim_seconds": d.sim_ns as f64 * 1e-9,
    })
}
