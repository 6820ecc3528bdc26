//! `DIR/report.md`: the numbers of `experiment.json` as tables, with the figures.

use std::fmt::Write as _;

use serde_json::Value;

use super::{Plan, RunCounts, LEARNERS};
use crate::choices::p_text;

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// `+1.23 ± 0.45` from `{mean, ci95: [lo, hi]}` (the interval's half-width).
fn pm(v: &Value, ci: &str) -> String {
    let m = f(&v["mean"]);
    let half = (f(&v[ci][1]) - f(&v[ci][0])) / 2.0;
    if half.is_finite() {
        format!("{m:+.2} ± {half:.2}")
    } else {
        format!("{m:+.2}")
    }
}

/// The report of `doc` (`experiment.json`).
pub(super) fn markdown(plan: &Plan, doc: &Value, figures: &[String], counts: &RunCounts) -> String {
    let r = &doc["results"];
    let p = &doc["plan"];
    let mut md = String::new();
    let _ = writeln!(md, "# Does learning make the team better? (headless)\n");
    let _ = writeln!(md, "`{}`\n", plan.command);
    let _ = writeln!(
        md,
        "{:.0} simulated hours; this run played {} jobs and took {} from an earlier one, in {:.1} min of wall-clock time.\n",
        counts.sim_s / 3600.0,
        counts.played,
        counts.reused,
        counts.wall_s / 60.0
    );
    let seeds = |v: &Value| {
        let a: Vec<u64> = v
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(Value::as_u64)
            .collect();
        match (a.first(), a.last()) {
            (Some(x), Some(y)) => format!("{x}–{y}"),
            _ => "none".into(),
        }
    };
    let _ = writeln!(
        md,
        "Each learner ({}) trains against each opponent for {} rounds of {} min from training seeds {} (learning and exploring, \
         state `{}`, min over `{}`, rewards `{}`). At rounds {} its frozen copy (no learning, ε = 0) plays {} round(s) from each of the \
         evaluation seeds {}, which no training or tuning used; the 9 fixed choices play the same games. A sample is an \
         evaluation seed's goal difference per round; a learner's is its mean over the training seeds. The family of {} \
         comparisons was declared in `experiment.json` before any game: paired t-tests over the evaluation seeds, \
         Holm-adjusted p, Bonferroni intervals (confidence 1 − 0.05 / {}).\n",
        LEARNERS.map(|a| a.paper_name()).join(", "),
        plan.rounds,
        plan.round_minutes,
        seeds(&p["training_seeds"]),
        plan.state.name(),
        plan.min_over.name(),
        crate::train::rewards_name(&plan.rewards),
        plan.checkpoints.iter().map(u32::to_string).collect::<Vec<_>>().join(", "),
        plan.eval_rounds,
        seeds(&p["evaluation_seeds"]),
        p["m"],
        p["m"],
    );
    for o in r["opponents"].as_array().into_iter().flatten() {
        let name = o["opponent"].as_str().unwrap_or("?");
        let _ = writeln!(md, "## against `{name}`\n");
        let _ = writeln!(md, "The 9 fixed choices (goal difference per round, 95 % interval over the evaluation seeds):\n");
        let _ = writeln!(
            md,
            "| formation \\ defender | left | middle | right |\n|---|---:|---:|---:|"
        );
        for (fi, formation) in ["attack", "normal", "defense"].iter().enumerate() {
            let cells: Vec<String> = (0..3)
                .map(|k| pm(&o["fixed"][fi * 3 + k]["goal_diff_per_round"], "ci95"))
                .collect();
            let _ = writeln!(md, "| {formation} | {} |", cells.join(" | "));
        }
        let declared = o["best_fixed_declared"].as_bool().unwrap_or(false);
        let _ = writeln!(
            md,
            "\nBest fixed choice: **{}** ({}); on these seeds the highest is {}.\n",
            o["best_fixed"].as_str().unwrap_or("?"),
            if declared {
                "declared from an earlier run"
            } else {
                "none declared: the highest here, chosen after the fact"
            },
            o["best_fixed_post_hoc"].as_str().unwrap_or("?")
        );
        let rounds: Vec<String> = plan
            .checkpoints
            .iter()
            .map(|c| format!("round {c}"))
            .collect();
        let _ = writeln!(
            md,
            "Frozen greedy policy on the evaluation seeds (mean over the training seeds, 95 % interval over them):\n\n| learner | {} | share of the declared best fixed margin |\n|---|{}---:|",
            rounds.join(" | "),
            "---:|".repeat(rounds.len())
        );
        for l in o["learners"].as_array().into_iter().flatten() {
            let cells: Vec<String> = l["evaluations"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|e| pm(e, "ci95_over_training_seeds"))
                .collect();
            let share = f(&l["share_of_best_margin"]);
            let name = LEARNERS
                .iter()
                .find(|a| Some(a.name()) == l["learner"].as_str())
                .map(|a| a.paper_name())
                .unwrap_or("?");
            let share = if share.is_finite() {
                format!("{:.0} %", share * 100.0)
            } else {
                "–".into()
            };
            let _ = writeln!(md, "| {name} | {} | {share} |", cells.join(" | "));
        }
        let _ = writeln!(md);
        for fig in figures
            .iter()
            .filter(|n| n.ends_with(&format!("-{name}.svg")))
        {
            let _ = writeln!(md, "![{fig}]({fig})\n");
        }
    }
    let _ = writeln!(md, "## The family\n");
    let _ = writeln!(
        md,
        "| comparison | mean | Bonferroni interval | p | Holm p | |\n|---|---:|---|---:|---:|---|"
    );
    for c in r["comparisons"].as_array().into_iter().flatten() {
        let _ = writeln!(
            md,
            "| {} | {:+.2} | [{:+.2}, {:+.2}] | {} | {} | {} |",
            c["comparison"].as_str().unwrap_or("?"),
            f(&c["mean"]),
            f(&c["bonferroni_interval"][0]),
            f(&c["bonferroni_interval"][1]),
            p_text(f(&c["p"])),
            p_text(f(&c["p_holm"])),
            if c["significant"].as_bool() == Some(true) {
                "**significant**"
            } else {
                ""
            }
        );
    }
    let rvb = &r["rule_based_vs_basic"];
    let _ = writeln!(
        md,
        "\n`rule-based` against `basic` on the evaluation seeds, each side once per seed: {} : {} goals, {} goals per round.",
        rvb["goals"]["rule-based"],
        rvb["goals"]["basic"],
        pm(&rvb["per_round"], "ci95")
    );
    md
}
