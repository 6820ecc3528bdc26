//! Where the time goes, as a waterfall: one row per hop in pipeline order, its p50 as a bar
//! that starts where the previous hops' p50s end, and its p99 as a thin bar from the same
//! start; then whole-path rows measured on their own (capture → frame written, capture →
//! robot) from zero, which the stacked p50s only approximate: percentiles do not add.
//! (`soccer report`'s `waterfall.svg`.)

use std::fmt::Write as _;

use crate::{escape, fmt_us};

const SVG_W: f64 = 1000.0;
const LABEL_X: f64 = 180.0;
const PLOT_X0: f64 = 190.0;
const PLOT_X1: f64 = 900.0;
const TOP: f64 = 86.0;
const ROW_H: f64 = 30.0;

/// One row of the waterfall.
#[derive(Debug, Clone, PartialEq)]
pub struct Row<'a> {
    /// The hop.
    pub name: &'a str,
    /// Its median, µs.
    pub p50_us: f64,
    /// Its 99th percentile, µs.
    pub p99_us: f64,
}

/// The waterfall of `hops` (stacked by p50, in the given order), then `totals` (each from
/// zero). Rows with non-finite or negative values are drawn as "no values".
pub fn render(hops: &[Row<'_>], totals: &[Row<'_>], title: &str, subtitle: &str) -> String {
    let ok = |r: &Row<'_>| r.p50_us.is_finite() && r.p99_us.is_finite() && r.p50_us >= 0.0;
    // Where each hop starts: the p50s before it.
    let mut starts = Vec::with_capacity(hops.len());
    let mut at = 0.0;
    for r in hops {
        starts.push(at);
        if ok(r) {
            at += r.p50_us;
        }
    }
    let stacked = at;
    let mut span = stacked;
    for (r, s) in hops.iter().zip(&starts) {
        if ok(r) {
            span = span.max(s + r.p99_us.max(r.p50_us));
        }
    }
    for r in totals.iter().filter(|r| ok(r)) {
        span = span.max(r.p99_us.max(r.p50_us));
    }
    let step = nice_step(span.max(1.0) / 8.0);
    let x_max = (span.max(1.0) / step).ceil() * step;
    let px = |us: f64| PLOT_X0 + (PLOT_X1 - PLOT_X0) * us / x_max;
    let rows = hops.len() + 1 + totals.len();
    let plot_y1 = TOP + ROW_H * rows as f64;
    let svg_h = plot_y1 + 90.0;

    let mut s = String::new();
    let _ = writeln!(s, r##"<?xml version="1.0" encoding="UTF-8"?>"##);
    let _ = writeln!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{SVG_W}" height="{svg_h}" viewBox="0 0 {SVG_W} {svg_h}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif">"##
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let mid = (PLOT_X0 + PLOT_X1) / 2.0;
    let _ = writeln!(
        s,
        r##"<text x="{mid}" y="32" font-size="20" font-weight="bold" text-anchor="middle">{}</text>"##,
        escape(title)
    );
    let _ = writeln!(
        s,
        r##"<text x="{mid}" y="56" font-size="13" fill="#444" text-anchor="middle">{}</text>"##,
        escape(subtitle)
    );
    // Vertical grid with µs labels.
    let _ = writeln!(s, r##"<g stroke="#e4e4e4" stroke-width="1">"##);
    let mut tick = 0.0;
    while tick <= x_max + step / 2.0 {
        let x = px(tick);
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{plot_y1}"/>"##
        );
        tick += step;
    }
    let _ = writeln!(s, "</g>");
    let _ = writeln!(
        s,
        r##"<g font-size="12" fill="#222" text-anchor="middle">"##
    );
    let mut tick = 0.0;
    while tick <= x_max + step / 2.0 {
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{}">{}</text>"##,
            px(tick),
            plot_y1 + 18.0,
            if tick == 0.0 {
                "0".to_string()
            } else {
                fmt_us(tick)
            }
        );
        tick += step;
    }
    let _ = writeln!(s, "</g>");
    let _ = writeln!(
        s,
        r##"<text x="{mid}" y="{}" font-size="14" text-anchor="middle">Time since capture (µs): dark bar p50, light bar p99 of each hop from where the p50s before it end</text>"##,
        plot_y1 + 44.0
    );

    let row = |s: &mut String, i: usize, r: &Row<'_>, start: f64, colour: &str| {
        let y = TOP + ROW_H * i as f64;
        let _ = writeln!(
            s,
            r##"<text x="{LABEL_X}" y="{:.1}" font-size="13" text-anchor="end" dominant-baseline="middle">{}</text>"##,
            y + ROW_H / 2.0,
            escape(r.name)
        );
        if !ok(r) {
            let _ = writeln!(
                s,
                r##"<text x="{PLOT_X0}" y="{:.1}" font-size="12" fill="#888" dominant-baseline="middle">no values</text>"##,
                y + ROW_H / 2.0
            );
            return;
        }
        let x0 = px(start);
        let _ = writeln!(
            s,
            r##"<rect x="{x0:.1}" y="{:.1}" width="{:.1}" height="6" fill="{colour}" fill-opacity="0.35"><title>{} p99 {} µs</title></rect>"##,
            y + ROW_H / 2.0 - 3.0,
            (px(start + r.p99_us.max(r.p50_us)) - x0).max(1.0),
            escape(r.name),
            fmt_us(r.p99_us)
        );
        let x1 = px(start + r.p50_us);
        let _ = writeln!(
            s,
            r##"<rect x="{x0:.1}" y="{:.1}" width="{:.1}" height="16" fill="{colour}"><title>{} p50 {} µs</title></rect>"##,
            y + ROW_H / 2.0 - 8.0,
            (x1 - x0).max(1.0),
            escape(r.name),
            fmt_us(r.p50_us)
        );
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" font-size="11" fill="#333" dominant-baseline="middle">{} / {}</text>"##,
            px(start + r.p99_us.max(r.p50_us)) + 6.0,
            y + ROW_H / 2.0,
            fmt_us(r.p50_us),
            fmt_us(r.p99_us)
        );
    };
    for (i, (r, start)) in hops.iter().zip(&starts).enumerate() {
        row(&mut s, i, r, *start, "#1f77b4");
    }
    let sum = Row {
        name: "sum of hop p50s",
        p50_us: stacked,
        p99_us: stacked,
    };
    row(&mut s, hops.len(), &sum, 0.0, "#7f7f7f");
    for (k, r) in totals.iter().enumerate() {
        row(&mut s, hops.len() + 1 + k, r, 0.0, "#d62728");
    }
    let sep = TOP + ROW_H * hops.len() as f64;
    let _ = writeln!(
        s,
        r##"<line x1="{}" y1="{sep}" x2="{PLOT_X1}" y2="{sep}" stroke="#333" stroke-dasharray="4 3"/>"##,
        LABEL_X - 120.0
    );
    let _ = writeln!(
        s,
        r##"<rect x="{PLOT_X0}" y="{TOP}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
        PLOT_X1 - PLOT_X0,
        plot_y1 - TOP
    );
    let _ = writeln!(s, "</svg>");
    s
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bars(svg: &str, title_prefix: &str) -> Vec<(f64, f64)> {
        // (x, width) of every bar whose tooltip starts with `title_prefix`.
        svg.lines()
            .filter(|l| l.starts_with("<rect x=") && l.contains(&format!("<title>{title_prefix}")))
            .map(|l| {
                let num = |key: &str| -> f64 {
                    let i = l.find(key).unwrap() + key.len();
                    l[i..].split('"').next().unwrap().parse().unwrap()
                };
                (num("x=\""), num("width=\""))
            })
            .collect()
    }

    #[test]
    fn each_hop_starts_where_the_p50s_before_it_end_and_totals_start_at_zero() {
        let hops = [
            Row {
                name: "a",
                p50_us: 100.0,
                p99_us: 300.0,
            },
            Row {
                name: "b",
                p50_us: 50.0,
                p99_us: 60.0,
            },
            Row {
                name: "c",
                p50_us: 200.0,
                p99_us: 400.0,
            },
        ];
        let totals = [Row {
            name: "whole",
            p50_us: 340.0,
            p99_us: 700.0,
        }];
        let svg = render(&hops, &totals, "t", "s");
        let scale = |us: f64| PLOT_X0 + (PLOT_X1 - PLOT_X0) * us / 700.0;
        let a = bars(&svg, "a p50");
        let b = bars(&svg, "b p50");
        let c = bars(&svg, "c p50");
        assert!((a[0].0 - scale(0.0)).abs() < 0.1, "{a:?}");
        assert!((b[0].0 - scale(100.0)).abs() < 0.1, "{b:?}");
        assert!((c[0].0 - scale(150.0)).abs() < 0.1, "{c:?}");
        assert!(
            (c[0].1 - (scale(350.0) - scale(150.0))).abs() < 0.2,
            "{c:?}"
        );
        let c99 = bars(&svg, "c p99");
        assert!(
            (c99[0].1 - (scale(550.0) - scale(150.0))).abs() < 0.2,
            "{c99:?}"
        );
        let whole = bars(&svg, "whole p99");
        assert!(
            (whole[0].0 - scale(0.0)).abs() < 0.1
                && (whole[0].1 - (scale(700.0) - scale(0.0))).abs() < 0.2
        );
        assert!(svg.contains("sum of hop p50s"));
        assert!(svg.contains(">350 / 350<"), "the stacked sum is labelled");
    }

    #[test]
    fn a_hop_without_values_is_said_and_does_not_shift_the_rest() {
        let hops = [
            Row {
                name: "a",
                p50_us: f64::NAN,
                p99_us: f64::NAN,
            },
            Row {
                name: "b",
                p50_us: 10.0,
                p99_us: 20.0,
            },
        ];
        let svg = render(&hops, &[], "t", "s");
        assert!(svg.contains("no values"));
        assert!((bars(&svg, "b p50")[0].0 - PLOT_X0).abs() < 0.1);
        assert_eq!(nice_step(0.7), 1.0);
        assert_eq!(nice_step(130.0), 200.0);
        assert_eq!(nice_step(400.0), 500.0);
    }
}
