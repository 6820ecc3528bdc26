//! Latency by percentile, as HdrHistogram's plotter draws it: x on the percentile scale
//! `1/(1-p)` (log, 0 % … 99.999 %), y in µs (log, whole decades), one line per hop with its
//! p99 in the legend (`soccer report`'s `latency.svg`).

use std::fmt::Write as _;

use crate::{escape, fmt_us};

const SVG_W: f64 = 1000.0;
const SVG_H: f64 = 620.0;
const PLOT_X0: f64 = 90.0;
const PLOT_X1: f64 = 700.0;
const PLOT_Y0: f64 = 80.0;
const PLOT_Y1: f64 = 540.0;
/// The x axis spans 1/(1-p) from 1 (0 %) to 10^X_DECADES (99.999 %).
const X_DECADES: f64 = 5.0;
const POINTS_PER_DECADE: usize = 60;

const COLOURS: [&str; 12] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#393b79", "#637939",
];

/// A µs value as an axis label.
fn us_label(decade: i32) -> String {
    if decade >= 0 {
        let v = 10u64.pow(decade as u32).to_string();
        // Thin groups of three for readability: 10 000.
        let mut out = String::new();
        for (i, c) in v.chars().enumerate() {
            if i > 0 && (v.len() - i).is_multiple_of(3) {
                out.push(' ');
            }
            out.push(c);
        }
        out
    } else {
        format!("{}", 10f64.powi(decade))
    }
}

/// The points (x = log10(1/(1-q)), y = µs) of a histogram's line: quantiles on a fine grid
/// up to where the data runs out (1/(1-q) = `count`), then the maximum. `value_us(q)` is the
/// histogram's value at quantile `q`, in µs; an empty histogram (`count` 0) has no points.
pub fn line_points(count: u64, max_us: f64, value_us: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let n = count;
    if n == 0 {
        return Vec::new();
    }
    let x_end = (n as f64).log10().clamp(0.0, X_DECADES);
    let steps = (x_end * POINTS_PER_DECADE as f64).ceil() as usize;
    let mut pts = Vec::with_capacity(steps + 2);
    for i in 0..=steps {
        let x = (i as f64 / POINTS_PER_DECADE as f64).min(x_end);
        let q = 1.0 - 10f64.powf(-x);
        pts.push((x, value_us(q)));
    }
    pts.push((x_end, max_us));
    pts
}

/// One line of the plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Line<'a> {
    /// The legend's name (and the line's tooltip).
    pub name: &'a str,
    /// `(x, y)` = (log10(1/(1-p)), µs), from [`line_points`].
    pub points: Vec<(f64, f64)>,
    /// The p99 the legend gives, µs.
    pub p99_us: f64,
    /// Stroke width.
    pub width: f64,
}

/// An SVG plot of latency by percentile: one line per entry of `lines` that has points
/// (the empty ones are left out), x on HdrHistogram's percentile scale (1/(1-p), log,
/// 0 % … 99.999 %), y in µs (log), with a legend giving each line's p99.
pub fn render(lines: &[Line<'_>], title: &str, subtitle: &str) -> String {
    let lines: Vec<&Line<'_>> = lines.iter().filter(|l| !l.points.is_empty()).collect();
    // The y range: whole decades around every plotted value (at least 1 ns).
    let floor_us = 0.001;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for line in &lines {
        for &(_, y) in &line.points {
            let y = y.max(floor_us);
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (1.0, 1000.0);
    }
    let d0 = lo.log10().floor() as i32;
    let mut d1 = hi.log10().ceil() as i32;
    if d1 <= d0 {
        d1 = d0 + 1;
    }
    let px = |x: f64| PLOT_X0 + (PLOT_X1 - PLOT_X0) * x / X_DECADES;
    let py = |us: f64| {
        let l = us.max(floor_us).log10();
        PLOT_Y1 - (PLOT_Y1 - PLOT_Y0) * (l - f64::from(d0)) / f64::from(d1 - d0)
    };

    let mut s = String::new();
    let _ = writeln!(s, r##"<?xml version="1.0" encoding="UTF-8"?>"##);
    let _ = writeln!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{SVG_W}" height="{SVG_H}" viewBox="0 0 {SVG_W} {SVG_H}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif">"##
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let _ = writeln!(
        s,
        r##"<text x="{}" y="32" font-size="20" font-weight="bold" text-anchor="middle">{}</text>"##,
        (PLOT_X0 + PLOT_X1) / 2.0,
        escape(title)
    );
    let _ = writeln!(
        s,
        r##"<text x="{}" y="56" font-size="13" fill="#444" text-anchor="middle">{}</text>"##,
        (PLOT_X0 + PLOT_X1) / 2.0,
        escape(subtitle)
    );

    // Grid and axes.
    let _ = writeln!(s, r##"<g stroke="#ddd" stroke-width="1">"##);
    for d in d0..d1 {
        for m in 2..10 {
            let y = py(f64::from(m) * 10f64.powi(d));
            let _ = writeln!(
                s,
                r##"<line x1="{PLOT_X0}" y1="{y:.1}" x2="{PLOT_X1}" y2="{y:.1}" stroke="#f0f0f0"/>"##
            );
        }
    }
    for d in d0..=d1 {
        let y = py(10f64.powi(d));
        let _ = writeln!(
            s,
            r##"<line x1="{PLOT_X0}" y1="{y:.1}" x2="{PLOT_X1}" y2="{y:.1}"/>"##
        );
    }
    for k in 0..=X_DECADES as i32 {
        let x = px(f64::from(k));
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{PLOT_Y0}" x2="{x:.1}" y2="{PLOT_Y1}"/>"##
        );
    }
    let _ = writeln!(s, "</g>");
    let _ = writeln!(
        s,
        r##"<rect x="{PLOT_X0}" y="{PLOT_Y0}" width="{}" height="{}" fill="none" stroke="#333" stroke-width="1"/>"##,
        PLOT_X1 - PLOT_X0,
        PLOT_Y1 - PLOT_Y0
    );
    let _ = writeln!(s, r##"<g font-size="12" fill="#222">"##);
    for (k, label) in ["0%", "90%", "99%", "99.9%", "99.99%", "99.999%"]
        .iter()
        .enumerate()
    {
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{}" text-anchor="middle">{label}</text>"##,
            px(k as f64),
            PLOT_Y1 + 18.0
        );
    }
    for d in d0..=d1 {
        let _ = writeln!(
            s,
            r##"<text x="{}" y="{:.1}" text-anchor="end" dominant-baseline="middle">{}</text>"##,
            PLOT_X0 - 8.0,
            py(10f64.powi(d)),
            us_label(d)
        );
    }
    let _ = writeln!(s, "</g>");
    let _ = writeln!(
        s,
        r##"<text x="{}" y="{}" font-size="14" text-anchor="middle">Percentile (log scale of 1/(1-p))</text>"##,
        (PLOT_X0 + PLOT_X1) / 2.0,
        PLOT_Y1 + 46.0
    );
    let _ = writeln!(
        s,
        r##"<text x="{}" y="{}" font-size="11" fill="#666" text-anchor="middle">Each line ends at its maximum, drawn at percentile 1 - 1/count (where its samples run out).</text>"##,
        (PLOT_X0 + PLOT_X1) / 2.0,
        PLOT_Y1 + 66.0
    );
    let mid_y = (PLOT_Y0 + PLOT_Y1) / 2.0;
    let _ = writeln!(
        s,
        r##"<text x="24" y="{mid_y}" font-size="14" text-anchor="middle" transform="rotate(-90 24 {mid_y})">Latency (µs, log scale)</text>"##
    );

    // Lines and legend.
    let _ = writeln!(
        s,
        r##"<text x="{}" y="{}" font-size="13" font-weight="bold">hop (p99, µs)</text>"##,
        PLOT_X1 + 24.0,
        PLOT_Y0 + 4.0
    );
    // 22 px per legend entry, closer if there are many.
    let legend_step = (22.0_f64).min((SVG_H - PLOT_Y0 - 40.0) / lines.len().max(1) as f64);
    for (i, line) in lines.iter().enumerate() {
        let name = line.name;
        let colour = COLOURS[i % COLOURS.len()];
        let dash = if i >= COLOURS.len() {
            r##" stroke-dasharray="6 3""##
        } else {
            ""
        };
        let width = line.width;
        let mut points = String::new();
        for &(x, y) in &line.points {
            let _ = write!(points, "{:.1},{:.1} ", px(x), py(y));
        }
        let _ = writeln!(
            s,
            r##"<polyline fill="none" stroke="{colour}" stroke-width="{width}"{dash} stroke-linejoin="round" points="{}"><title>{}</title></polyline>"##,
            points.trim_end(),
            escape(name)
        );
        let ly = PLOT_Y0 + 26.0 + legend_step * i as f64;
        let lx = PLOT_X1 + 24.0;
        let _ = writeln!(
            s,
            r##"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{colour}" stroke-width="{width}"{dash}/>"##,
            lx + 28.0
        );
        let _ = writeln!(
            s,
            r##"<text x="{}" y="{ly}" font-size="13" dominant-baseline="middle">{} ({})</text>"##,
            lx + 36.0,
            escape(name),
            fmt_us(line.p99_us)
        );
    }
    if lines.is_empty() {
        let _ = writeln!(
            s,
            r##"<text x="{}" y="{mid_y}" font-size="16" text-anchor="middle" fill="#888">no values</text>"##,
            (PLOT_X0 + PLOT_X1) / 2.0
        );
    }
    let _ = writeln!(s, "</svg>");
    s
}
