//! Line charts: the score curves of `soccer train` and the figures of `soccer experiment`
//! (Fig. 9–11 style: a saw-toothed score per round and its regression line, bands for
//! confidence intervals), and the least-squares line the regression series draw.

use std::fmt::Write as _;

use crate::escape;

/// One line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points, in order of x.
    pub points: Vec<(f64, f64)>,
    /// SVG colour.
    pub color: &'static str,
    /// Stroke width.
    pub width: f64,
    /// Dashed stroke.
    pub dashed: bool,
    /// A dot at every point.
    pub markers: bool,
}

impl Series {
    /// A solid line.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>, color: &'static str) -> Series {
        Series {
            label: label.into(),
            points,
            color,
            width: 1.5,
            dashed: false,
            markers: false,
        }
    }

    /// A thicker dashed line (a trend line).
    pub fn trend(label: impl Into<String>, points: Vec<(f64, f64)>, color: &'static str) -> Series {
        Series {
            label: label.into(),
            points,
            color,
            width: 2.5,
            dashed: true,
            markers: false,
        }
    }

    /// The regression line of `data` over its x range, labelled with its slope.
    pub fn regression_of(label: &str, data: &[(f64, f64)], color: &'static str) -> Option<Series> {
        let (slope, intercept) = linear_fit(data)?;
        let x0 = data.first()?.0;
        let x1 = data.last()?.0;
        Some(Series::trend(
            format!("{label} trend ({slope:+.3}/round)"),
            vec![(x0, intercept + slope * x0), (x1, intercept + slope * x1)],
            color,
        ))
    }
}

/// A shaded band between two curves (a confidence interval).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// `(x, low, high)`.
    pub points: Vec<(f64, f64, f64)>,
    /// SVG colour.
    pub color: &'static str,
}

/// A chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    /// Title at the top.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Lines, drawn in order.
    pub series: Vec<Series>,
    /// Bands, drawn under the lines.
    pub bands: Vec<Band>,
    /// Force 0 into the y range.
    pub y_from_zero: bool,
}

/// Colours for up to six series.
pub const PALETTE: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
];

const W: f64 = 760.0;
const H: f64 = 440.0;
const LEFT: f64 = 64.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 56.0;

/// A "nice" tick step (1, 2 or 5 × 10^k) for about `target` ticks over `span`.
pub fn tick_step(span: f64, target: usize) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

fn fmt_tick(v: f64, step: f64) -> String {
    if step >= 1.0 {
        format!("{v:.0}")
    } else if step >= 0.1 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// The chart as an SVG document.
pub fn render(chart: &Chart) -> String {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in &chart.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                xs.push(x);
                ys.push(y);
            }
        }
    }
    for b in &chart.bands {
        for &(x, lo, hi) in &b.points {
            if x.is_finite() && lo.is_finite() && hi.is_finite() {
                xs.push(x);
                ys.push(lo);
                ys.push(hi);
            }
        }
    }
    let fold = |v: &[f64], init: f64, f: fn(f64, f64) -> f64| v.iter().copied().fold(init, f);
    let (mut x0, mut x1) = (
        fold(&xs, f64::INFINITY, f64::min),
        fold(&xs, f64::NEG_INFINITY, f64::max),
    );
    let (mut y0, mut y1) = (
        fold(&ys, f64::INFINITY, f64::min),
        fold(&ys, f64::NEG_INFINITY, f64::max),
    );
    if !x0.is_finite() {
        (x0, x1) = (0.0, 1.0);
    }
    if !y0.is_finite() {
        (y0, y1) = (0.0, 1.0);
    }
    if chart.y_from_zero {
        y0 = y0.min(0.0);
        y1 = y1.max(0.0);
    }
    if x1 - x0 < 1e-9 {
        x1 = x0 + 1.0;
    }
    if y1 - y0 < 1e-9 {
        y1 = y0 + 1.0;
    }
    let ystep = tick_step(y1 - y0, 6);
    let y0 = (y0 / ystep).floor() * ystep;
    let y1 = (y1 / ystep).ceil() * ystep;
    // Whole numbers on x when every x is one (rounds).
    let integral = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .all(|p| p.0.fract() == 0.0);
    let xstep = tick_step(x1 - x0, 10).max(if integral { 1.0 } else { 0.0 });
    let pw = W - LEFT - RIGHT;
    let ph = H - TOP - BOTTOM;
    let px = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
    let py = |y: f64| TOP + (y1 - y) / (y1 - y0) * ph;

    let legend_rows = chart.series.len().div_ceil(2);
    let total_h = H + legend_rows as f64 * 16.0 + if legend_rows > 0 { 8.0 } else { 0.0 };
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{total_h}" viewBox="0 0 {W} {total_h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        out,
        r#"<rect width="{W}" height="{total_h}" fill="white"/>"#
    );
    // A title too wide for one line (about 8.5 px per character at 15 px bold) is split at
    // its first ": ", the rest in a smaller line below.
    let wide = chart.title.chars().count() as f64 * 8.5 > W - 20.0;
    match chart.title.split_once(": ").filter(|_| wide) {
        Some((head, rest)) => {
            let _ = writeln!(
                out,
                r#"<text x="{}" y="17" text-anchor="middle" font-size="15" font-weight="bold">{}</text><text x="{}" y="33" text-anchor="middle" font-size="12">{}</text>"#,
                W / 2.0,
                escape(head),
                W / 2.0,
                escape(rest)
            );
        }
        None => {
            let _ = writeln!(
                out,
                r#"<text x="{}" y="22" text-anchor="middle" font-size="15" font-weight="bold">{}</text>"#,
                W / 2.0,
                escape(&chart.title)
            );
        }
    }
    // Grid and ticks.
    let mut y = y0;
    while y <= y1 + ystep * 1e-6 {
        let yy = py(y);
        let _ = writeln!(
            out,
            r##"<line x1="{LEFT}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#e0e0e0"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            LEFT + pw,
            LEFT - 6.0,
            yy + 4.0,
            fmt_tick(y, ystep)
        );
        y += ystep;
    }
    let mut x = (x0 / xstep).ceil() * xstep;
    while x <= x1 + xstep * 1e-6 {
        let xx = px(x);
        let _ = writeln!(
            out,
            r##"<line x1="{xx:.1}" y1="{TOP}" x2="{xx:.1}" y2="{:.1}" stroke="#f0f0f0"/><text x="{xx:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            TOP + ph,
            TOP + ph + 16.0,
            fmt_tick(x, xstep)
        );
        x += xstep;
    }
    let _ = writeln!(
        out,
        r#"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#
    );
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
        LEFT + pw / 2.0,
        H - 14.0,
        escape(&chart.x_label)
    );
    let _ = writeln!(
        out,
        r#"<text x="16" y="{:.1}" text-anchor="middle" transform="rotate(-90 16 {:.1})">{}</text>"#,
        TOP + ph / 2.0,
        TOP + ph / 2.0,
        escape(&chart.y_label)
    );
    // Bands.
    for b in &chart.bands {
        let pts: Vec<_> = b
            .points
            .iter()
            .filter(|(x, lo, hi)| x.is_finite() && lo.is_finite() && hi.is_finite())
            .collect();
        if pts.len() < 2 {
            continue;
        }
        let mut d = String::new();
        for (k, (x, _, hi)) in pts.iter().enumerate() {
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if k == 0 { "M" } else { "L" },
                px(*x),
                py(*hi)
            );
        }
        for (x, lo, _) in pts.iter().rev() {
            let _ = write!(d, "L{:.1},{:.1} ", px(*x), py(*lo));
        }
        let _ = writeln!(
            out,
            r#"<path d="{}Z" fill="{}" fill-opacity="0.15" stroke="none"/>"#,
            d, b.color
        );
    }
    // Lines.
    for s in &chart.series {
        let pts: Vec<_> = s
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        if pts.is_empty() {
            continue;
        }
        let mut d = String::new();
        for (k, (x, y)) in pts.iter().enumerate() {
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if k == 0 { "M" } else { "L" },
                px(*x),
                py(*y)
            );
        }
        let dash = if s.dashed {
            r#" stroke-dasharray="8 5""#
        } else {
            ""
        };
        let _ = writeln!(
            out,
            r#"<path d="{}" fill="none" stroke="{}" stroke-width="{}"{dash}/>"#,
            d.trim_end(),
            s.color,
            s.width
        );
        if s.markers {
            for (x, y) in &pts {
                let _ = writeln!(
                    out,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="2.5" fill="{}"/>"#,
                    px(*x),
                    py(*y),
                    s.color
                );
            }
        }
    }
    // Legend, in two columns under the plot.
    for (k, s) in chart.series.iter().enumerate() {
        let lx = LEFT + (k % 2) as f64 * pw / 2.0;
        let ly = H + 4.0 + (k / 2) as f64 * 16.0;
        let dash = if s.dashed {
            r#" stroke-dasharray="8 5""#
        } else {
            ""
        };
        let _ = writeln!(
            out,
            r#"<line x1="{lx:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="{}"{dash}/><text x="{:.1}" y="{:.1}">{}</text>"#,
            ly - 4.0,
            lx + 26.0,
            ly - 4.0,
            s.color,
            s.width,
            lx + 32.0,
            ly,
            escape(&s.label)
        );
    }
    out.push_str("</svg>\n");
    out
}

/// Least-squares line `y = slope · x + intercept`; `None` with fewer than two distinct x.
pub fn linear_fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_of_a_line_is_the_line() {
        let pts: Vec<_> = (0..10).map(|i| (i as f64, 2.0 * i as f64 - 1.0)).collect();
        let (m, b) = linear_fit(&pts).unwrap();
        assert!((m - 2.0).abs() < 1e-12 && (b + 1.0).abs() < 1e-12);
        assert!(linear_fit(&[(1.0, 1.0)]).is_none());
        assert!(linear_fit(&[(1.0, 1.0), (1.0, 2.0)]).is_none());
    }

    #[test]
    fn ticks_are_nice() {
        assert_eq!(tick_step(10.0, 5), 2.0);
        assert_eq!(tick_step(48.0, 10), 5.0);
        assert!((tick_step(0.9, 6) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn a_chart_renders_to_svg_with_every_series() {
        let c = Chart {
            title: "a < b".into(),
            x_label: "round".into(),
            y_label: "goals".into(),
            series: vec![
                Series::line("for", vec![(1.0, 2.0), (2.0, 3.0)], PALETTE[0]),
                Series::regression_of("for", &[(1.0, 2.0), (2.0, 3.0)], PALETTE[1]).unwrap(),
            ],
            bands: vec![Band {
                points: vec![(1.0, 1.0, 3.0), (2.0, 2.0, 4.0)],
                color: PALETTE[0],
            }],
            y_from_zero: true,
        };
        let svg = render(&c);
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert!(svg.contains("a &lt; b"));
        assert_eq!(svg.matches("<path").count(), 3);
    }

    #[test]
    fn every_text_of_a_chart_is_escaped() {
        let c = Chart {
            title: r#"the "best" <team> & 'others'"#.into(),
            x_label: "x & y".into(),
            y_label: "a < b".into(),
            series: vec![Series::line(
                "it's",
                vec![(1.0, 2.0), (2.0, 3.0)],
                PALETTE[0],
            )],
            ..Chart::default()
        };
        let svg = render(&c);
        assert!(svg.contains("the &quot;best&quot; &lt;team&gt; &amp; &apos;others&apos;"));
        assert!(svg.contains(">x &amp; y<") && svg.contains(">a &lt; b<"));
        assert!(svg.contains(">it&apos;s<"));
    }
}
