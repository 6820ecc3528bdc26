//! The figures: each team's learning curve against each opponent with its 95 % band
//! (Fig. 9, Fig. 11 a–d style) and the trend lines of the goal difference (Fig. 10, 11 e).

use std::collections::BTreeMap;
use std::path::Path;

use charts::line::{self as plot, Band, Chart, Series};

use super::jobs::Team;
use super::series::{ga, gd, gf, Series2};
use super::{write, OPPONENTS};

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

/// Writes the figures into `out`; returns their file names.
pub(super) fn write_figures(
    out: &Path,
    curves: &BTreeMap<(Team, u8), Series2>,
) -> anyhow::Result<Vec<String>> {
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
    Ok(figures)
}
