//! The experiment's jobs, each deterministic given the plan, each saved as
//! `DIR/jobs/<name>.json` when it finishes (with the parameters it was run with, so a file
//! of another plan is never taken for this one's):
//! * **fixed**: one of the 9 fixed choices against one opponent, on every evaluation seed;
//! * **learn**: one learner against one opponent from one training seed: it trains for the
//!   plan's rounds (learning and exploring, as `soccer train` does) and at every checkpoint
//!   (round 0, every `eval_every` rounds, the last) its frozen copy (no learning, no
//!   exploration) plays every evaluation seed;
//! * **rule-based vs basic**: `rule-based` against a `basic` team on our side and the
//!   other way round, on every evaluation seed.
//!
//! An evaluation game is `soccer choices`'s: `eval_rounds` rounds from seed `e`, the
//! tie-breaking draws of a frozen policy seeded by `e`, so the same saved policy gives the
//! same games in both.

use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::Context as _;
use field_sim::opponents::OpponentKind;
use serde_json::{json, Value};
use strategy::learned::{Algorithm, AlphaSchedule, Choice, FormationPolicy, LearnParams, Rewards};

use super::Plan;
use crate::choices::choice_arg_name;
use crate::headless::{play_round, round_seed, OurTeam, RoundConfig, VisionModel};
use crate::train::{frozen_options, new_policy_with, pitch, play_rounds, rewards_name, RunSpec};

/// One job of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Job {
    Fixed {
        opponent: OpponentKind,
        choice: Choice,
    },
    Learn {
        opponent: OpponentKind,
        algo: Algorithm,
        seed: u64,
    },
    RuleVsBasic,
}

impl Job {
    /// Its file name under `DIR/jobs/`, without `.json`.
    pub(super) fn name(&self) -> String {
        match self {
            Job::Fixed { opponent, choice } => format!(
                "fixed-{}-{}",
                opponent.name(),
                choice_arg_name(*choice).replace('/', "-")
            ),
            Job::Learn {
                opponent,
                algo,
                seed,
            } => format!("learn-{}-{}-seed{seed}", algo.name(), opponent.name()),
            Job::RuleVsBasic => "rule-based-vs-basic".to_string(),
        }
    }

    /// Everything its result depends on: a saved result is reused only if this matches.
    pub(super) fn spec(&self, plan: &Plan) -> Value {
        let eval = json!({
            "seeds": plan.evaluation_seeds,
            "rounds": plan.eval_rounds,
            "round_minutes": plan.round_minutes,
        });
        match self {
            Job::Fixed { opponent, choice } => json!({
                "kind": "fixed",
                "opponent": opponent.name(),
                "choice": choice_arg_name(*choice),
                "eval": eval,
            }),
            Job::Learn {
                opponent,
                algo,
                seed,
            } => {
                let mut spec = json!({
                "kind": "learn",
                "opponent": opponent.name(),
                "algo": algo.name(),
                "training_seed": seed,
                "rounds": plan.rounds,
                "round_minutes": plan.round_minutes,
                "state": plan.state.name(),
                "min_over": plan.min_over.name(),
                "checkpoints": plan.checkpoints,
                "eval": eval,
                });
                // As in the plan: named only when not the paper's.
                if plan.rewards != Rewards::PAPER {
                    spec["rewards"] = json!(rewards_name(&plan.rewards));
                }
                if plan.alpha_decay != 1.0 {
                    spec["alpha_decay"] = json!(plan.alpha_decay);
                }
                if plan.alpha_schedule != AlphaSchedule::Global {
                    spec["alpha_schedule"] = json!(plan.alpha_schedule.name());
                }
                spec
            }
            Job::RuleVsBasic => json!({ "kind": "rule-based-vs-basic", "eval": eval }),
        }
    }

    /// Simulated time it plays, for the progress bar.
    pub(super) fn expected_ns(&self, plan: &Plan) -> f64 {
        let round = plan.round_minutes * 60e9;
        let eval = plan.evaluation_seeds.len() as f64 * plan.eval_rounds as f64 * round;
        match self {
            Job::Fixed { .. } => eval,
            Job::Learn { .. } => plan.rounds as f64 * round + plan.checkpoints.len() as f64 * eval,
            Job::RuleVsBasic => 2.0 * eval,
        }
    }
}

/// Adds a run's simulated time to the experiment's total as it goes.
struct Progress<'a> {
    done: &'a AtomicU64,
    last: u64,
}

impl Progress<'_> {
    fn new(done: &AtomicU64) -> Progress<'_> {
        Progress { done, last: 0 }
    }

    fn at(&mut self, t: u64) {
        if t > self.last {
            self.done.fetch_add(t - self.last, Ordering::Relaxed);
            self.last = t;
        }
    }
}

/// Runs `job`; returns its result (the body of its file).
pub(super) fn run(job: &Job, plan: &Plan, done_ns: &AtomicU64) -> anyhow::Result<Value> {
    match *job {
        Job::Fixed { opponent, choice } => {
            let (diffs, sim_ns) = evaluate(plan, opponent, done_ns, |_| {
                Ok(FormationPolicy::fixed(pitch(), choice))
            })?;
            Ok(json!({ "per_eval_seed": diffs, "sim_ns": sim_ns }))
        }
        Job::Learn {
            opponent,
            algo,
            seed,
        } => learn(plan, opponent, algo, seed, done_ns),
        Job::RuleVsBasic => rule_vs_basic(plan, done_ns),
    }
}

/// Plays every evaluation seed with the policy `policy_for(e)`; returns each seed's goal
/// difference per round, and the simulated time.
fn evaluate(
    plan: &Plan,
    opponent: OpponentKind,
    done_ns: &AtomicU64,
    mut policy_for: impl FnMut(u64) -> anyhow::Result<FormationPolicy>,
) -> anyhow::Result<(Vec<f64>, u64)> {
    let mut diffs = Vec::with_capacity(plan.evaluation_seeds.len());
    let mut sim_ns = 0;
    for &e in &plan.evaluation_seeds {
        let mut policy = policy_for(e)?;
        let spec = RunSpec {
            opponent,
            rounds: plan.eval_rounds,
            round_minutes: plan.round_minutes,
            seed: e,
            vision: VisionModel::MEASURED,
        };
        let mut p = Progress::new(done_ns);
        let out = play_rounds(&spec, &mut policy, &mut |_, _| {}, &mut |t| p.at(t))?;
        let diff: i64 = out
            .rounds
            .iter()
            .map(|r| r.goals_for as i64 - r.goals_against as i64)
            .sum();
        diffs.push(diff as f64 / plan.eval_rounds as f64);
        sim_ns += out.sim_ns;
    }
    Ok((diffs, sim_ns))
}

/// A frozen, greedy copy of `trained`, its tie-breaking draws seeded by `seed`.
fn freeze(
    trained: &FormationPolicy,
    algo: Algorithm,
    params: &LearnParams,
    seed: u64,
) -> anyhow::Result<FormationPolicy> {
    let mut p = FormationPolicy::learning(pitch(), algo, params, frozen_options(seed))?;
    p.copy_tables_from(trained)?;
    Ok(p)
}

fn learn(
    plan: &Plan,
    opponent: OpponentKind,
    algo: Algorithm,
    seed: u64,
    done_ns: &AtomicU64,
) -> anyhow::Result<Value> {
    let params = LearnParams {
        state: plan.state,
        min_over: plan.min_over,
        alpha_decay: plan.alpha_decay,
        alpha_schedule: plan.alpha_schedule,
        ..LearnParams::default()
    };
    let mut policy = new_policy_with(algo, seed, &params, plan.rewards)?;
    let mut training = Vec::with_capacity(plan.rounds as usize);
    let mut evals = Vec::with_capacity(plan.checkpoints.len());
    let mut sim_ns = 0u64;
    let mut round = 0u32;
    for &checkpoint in &plan.checkpoints {
        // The rounds `soccer train --seed <seed>` plays, in its order.
        while round < checkpoint {
            let cfg = RoundConfig {
                vision: VisionModel::MEASURED,
                ..RoundConfig::new(opponent, plan.round_minutes, round_seed(seed, round as u64))
            };
            let mut p = Progress::new(done_ns);
            crate::interrupt::check()?;
            let r = play_round(&cfg, OurTeam::Strategy(&mut policy), &mut |t| p.at(t))?;
            training.push([r.goals_for, r.goals_against]);
            sim_ns += r.sim_ns;
            round += 1;
        }
        let (diffs, t) = evaluate(plan, opponent, done_ns, |e| {
            freeze(&policy, algo, &params, e)
        })?;
        sim_ns += t;
        evals.push(diffs);
    }
    let policy_dir = plan.out.join("policies");
    std::fs::create_dir_all(&policy_dir)
        .with_context(|| format!("creating {}", policy_dir.display()))?;
    let prefix = format!("{}-{}-seed{seed}", algo.name(), opponent.name());
    policy
        .save(&policy_dir, &prefix)
        .with_context(|| format!("saving the policy {prefix} in {}", policy_dir.display()))?;
    Ok(json!({
        "training": training,
        "eval": evals,
        "sim_ns": sim_ns,
    }))
}

fn rule_vs_basic(plan: &Plan, done_ns: &AtomicU64) -> anyhow::Result<Value> {
    let mut per_seed = Vec::new();
    let mut sim_ns = 0u64;
    for &e in &plan.evaluation_seeds {
        // [rule-based goals, basic goals]: rule-based as the opponent, then on our side.
        let mut sides = [[0u32; 2]; 2];
        for r in 0..plan.eval_rounds {
            for (k, (them, us)) in [
                (OpponentKind::RuleBased, OpponentKind::Basic),
                (OpponentKind::Basic, OpponentKind::RuleBased),
            ]
            .into_iter()
            .enumerate()
            {
                let cfg = RoundConfig {
                    vision: VisionModel::PERFECT,
                    ..RoundConfig::new(them, plan.round_minutes, round_seed(e, r as u64))
                };
                let mut p = Progress::new(done_ns);
                crate::interrupt::check()?;
                let res = play_round(&cfg, OurTeam::Builtin(us), &mut |t| p.at(t))?;
                let (rb, basic) = if k == 0 {
                    (res.goals_against, res.goals_for)
                } else {
                    (res.goals_for, res.goals_against)
                };
                sides[k][0] += rb;
                sides[k][1] += basic;
                sim_ns += res.sim_ns;
            }
        }
        per_seed.push(sides);
    }
    Ok(json!({ "per_eval_seed": per_seed, "sim_ns": sim_ns }))
}
