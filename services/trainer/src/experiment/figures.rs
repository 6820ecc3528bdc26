//! The figures: per opponent, the learning curves on the evaluation seeds with their bands
//! (the fixed default and the best fixed choice as lines), the regret against the best
//! fixed choice, and the 9 fixed choices as a heat map.

use charts::heat::{self, Grid};
use charts::line::{self as plot, Band, Chart, Series, PALETTE};
use serde_json::Value;

use super::analysis::Data;
use super::{write, Plan, LEARNERS};
use crate::choices::{choice_by_arg_name, choice_index, DEFAULT_INDEX};
use crate::stats::mean_ci95;

/// Writes the figures into the output folder; returns their file names.
pub(super) fn write_all(plan: &Plan, data: &Data, results: &Value) -> anyhow::Result<Vec<String>> {
    let mut names = Vec::new();
    for (oi, (o, r)) in plan
        .opponents
        .iter()
        .zip(results["opponents"].as_array().into_iter().flatten())
        .enumerate()
    {
        let rounds = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
            plan.checkpoints
                .iter()
                .enumerate()
                .map(|(k, c)| (*c as f64, f(k)))
                .collect()
        };
        let flat = |v: f64| rounds(&|_| v);
        let fixed_mean = |ci: usize| mean_ci95(&data.fixed[&(oi, ci)]).0;
        let best = r["best_fixed"].as_str().unwrap_or("normal/middle");
        let best_index = choice_by_arg_name(best).map_or(DEFAULT_INDEX, choice_index);
        let mut series = Vec::new();
        let mut bands = Vec::new();
        let mut regret = Vec::new();
        for (ai, a) in LEARNERS.iter().enumerate() {
            let color = PALETTE[ai];
            let stats: Vec<(f64, f64)> = (0..plan.checkpoints.len())
                .map(|k| mean_ci95(&data.per_training_seed(oi, ai, k)))
                .collect();
            let mut line = Series::line(a.paper_name(), rounds(&|k| stats[k].0), color);
            line.markers = true;
            series.push(line);
            bands.push(Band {
                points: plan
                    .checkpoints
                    .iter()
                    .zip(&stats)
                    .filter(|(_, s)| s.1.is_finite())
                    .map(|(c, s)| (*c as f64, s.0 - s.1, s.0 + s.1))
                    .collect(),
                color,
            });
            let b = fixed_mean(best_index);
            regret.push(Series::line(
                a.paper_name(),
                rounds(&|k| b - stats[k].0),
                color,
            ));
        }
        series.push(Series::trend(
            "normal / middle (fixed default)",
            flat(fixed_mean(DEFAULT_INDEX)),
            "#7f7f7f",
        ));
        if best_index != DEFAULT_INDEX {
            series.push(Series::trend(
                format!("{best} (best fixed)"),
                flat(fixed_mean(best_index)),
                "#000000",
            ));
        }
        let curves = Chart {
            title: format!(
                "Frozen greedy policy on the evaluation seeds vs {}",
                o.name()
            ),
            x_label: "training rounds".into(),
            y_label: "goal difference per round".into(),
            series,
            bands,
            y_from_zero: false,
        };
        let mut zero = Series::trend("best fixed choice", flat(0.0), "#000000");
        zero.dashed = true;
        regret.push(zero);
        let regret = Chart {
            title: format!(
                "Regret against the best fixed choice ({best}) vs {}",
                o.name()
            ),
            x_label: "training rounds".into(),
            y_label: "best fixed - learner, goals per round".into(),
            series: regret,
            bands: Vec::new(),
            y_from_zero: true,
        };
        let values: Vec<Vec<f64>> = (0..3)
            .map(|f| (0..3).map(|p| fixed_mean(f * 3 + p)).collect())
            .collect();
        let text: Vec<Vec<String>> = (0..3)
            .map(|f| {
                (0..3)
                    .map(|p| {
                        let (m, h) = mean_ci95(&data.fixed[&(oi, f * 3 + p)]);
                        format!("{m:+.2} ± {h:.2}")
                    })
                    .collect()
            })
            .collect();
        let subtitle = format!(
            "goal difference per round, {} evaluation seeds, 95 % interval; white: normal / middle",
            plan.evaluation_seeds.len()
        );
        let title = format!("The 9 fixed choices vs {}", o.name());
        let grid = Grid {
            title: &title,
            subtitle: &subtitle,
            rows_label: "formation",
            columns_label: "defender",
            rows: &["attack", "normal", "defense"],
            columns: &["left", "middle", "right"],
            values: &values,
            text: &text,
            reference: fixed_mean(DEFAULT_INDEX),
            marked: Some((1, 1)),
        };
        for (name, svg) in [
            (format!("curves-{}.svg", o.name()), plot::render(&curves)),
            (format!("regret-{}.svg", o.name()), plot::render(&regret)),
            (format!("choices-{}.svg", o.name()), heat::render(&grid)),
        ] {
            write(&plan.out.join(&name), svg.as_bytes())?;
            names.push(name);
        }
    }
    Ok(names)
}
