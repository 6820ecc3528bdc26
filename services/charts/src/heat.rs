//! A heat map: a small grid of values (rows × columns), each cell coloured by how far its
//! value lies above or below a reference (blue above, red below, white at it) and labelled
//! with its text. `soccer experiment` draws the 9 fixed choices of each opponent with it
//! (formation × defender position, the default as the reference).

use std::fmt::Write as _;

use crate::escape;

const CELL_W: f64 = 150.0;
const CELL_H: f64 = 64.0;
const LEFT: f64 = 110.0;
const TOP: f64 = 84.0;

/// A grid to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid<'a> {
    /// Title at the top.
    pub title: &'a str,
    /// A line under the title.
    pub subtitle: &'a str,
    /// What the rows are (drawn above the row labels).
    pub rows_label: &'a str,
    /// What the columns are.
    pub columns_label: &'a str,
    /// One label per row.
    pub rows: &'a [&'a str],
    /// One label per column.
    pub columns: &'a [&'a str],
    /// `values[row][column]`; a non-finite value is drawn grey.
    pub values: &'a [Vec<f64>],
    /// The text of each cell, `text[row][column]`.
    pub text: &'a [Vec<String>],
    /// The value drawn white.
    pub reference: f64,
    /// A cell drawn with a heavy border (the reference cell, say).
    pub marked: Option<(usize, usize)>,
}

/// The colour of `v`: white at `reference`, saturating to blue at `reference + span` and to
/// red at `reference − span`.
fn color(v: f64, reference: f64, span: f64) -> String {
    if !v.is_finite() {
        return "#cccccc".to_string();
    }
    let t = ((v - reference) / span.max(1e-9)).clamp(-1.0, 1.0);
    let fade = |full: f64| (255.0 - (255.0 - full) * t.abs()).round() as u8;
    let (r, g, b) = if t >= 0.0 {
        (fade(33.0), fade(102.0), fade(172.0))
    } else {
        (fade(178.0), fade(24.0), fade(43.0))
    };
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// The SVG document of `grid`.
pub fn render(grid: &Grid<'_>) -> String {
    let span = grid
        .values
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .map(|v| (v - grid.reference).abs())
        .fold(0.0, f64::max);
    let w = LEFT + CELL_W * grid.columns.len() as f64 + 20.0;
    let h = TOP + CELL_H * grid.rows.len() as f64 + 20.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="13">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="10" y="22" font-size="15" font-weight="bold">{}</text>"#,
        escape(grid.title)
    );
    let _ = writeln!(
        s,
        r##"<text x="10" y="42" fill="#444">{}</text>"##,
        escape(grid.subtitle)
    );
    let _ = writeln!(
        s,
        r##"<text x="{}" y="{}" text-anchor="middle" fill="#444">{}</text>"##,
        LEFT + CELL_W * grid.columns.len() as f64 / 2.0,
        TOP - 26.0,
        escape(grid.columns_label)
    );
    let _ = writeln!(
        s,
        r##"<text x="10" y="{}" fill="#444">{}</text>"##,
        TOP - 8.0,
        escape(grid.rows_label)
    );
    for (c, label) in grid.columns.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            LEFT + CELL_W * (c as f64 + 0.5),
            TOP - 8.0,
            escape(label)
        );
    }
    for (r, label) in grid.rows.iter().enumerate() {
        let y = TOP + CELL_H * r as f64;
        let _ = writeln!(
            s,
            r#"<text x="10" y="{}">{}</text>"#,
            y + CELL_H / 2.0 + 5.0,
            escape(label)
        );
        for c in 0..grid.columns.len() {
            let x = LEFT + CELL_W * c as f64;
            let v = grid
                .values
                .get(r)
                .and_then(|row| row.get(c))
                .copied()
                .unwrap_or(f64::NAN);
            let (stroke, width) = if grid.marked == Some((r, c)) {
                ("#000", 3.0)
            } else {
                ("#fff", 1.0)
            };
            let _ = writeln!(
                s,
                r##"<rect x="{x}" y="{y}" width="{CELL_W}" height="{CELL_H}" fill="{}" stroke="{stroke}" stroke-width="{width}"/>"##,
                color(v, grid.reference, span)
            );
            let text = grid
                .text
                .get(r)
                .and_then(|row| row.get(c))
                .map(String::as_str)
                .unwrap_or("");
            // White on the darker half of the scale.
            let strong = v.is_finite() && (v - grid.reference).abs() > 0.6 * span;
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}" text-anchor="middle" fill="{}">{}</text>"#,
                x + CELL_W / 2.0,
                y + CELL_H / 2.0 + 5.0,
                if strong { "white" } else { "black" },
                escape(text)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_at_the_reference_blue_above_red_below() {
        assert_eq!(color(1.0, 1.0, 2.0), "#ffffff");
        assert_eq!(color(3.0, 1.0, 2.0), "#2166ac");
        assert_eq!(color(-5.0, 1.0, 2.0), "#b2182b");
        assert_eq!(color(f64::NAN, 1.0, 2.0), "#cccccc");
    }

    #[test]
    fn every_cell_is_drawn_with_its_text_escaped() {
        let values = vec![vec![1.0, 2.0], vec![0.0, f64::NAN]];
        let text = vec![
            vec!["a".to_string(), "b<".to_string()],
            vec!["c".to_string(), "d".to_string()],
        ];
        let svg = render(&Grid {
            title: "t & u",
            subtitle: "s",
            rows_label: "rows",
            columns_label: "cols",
            rows: &["r0", "r1"],
            columns: &["c0", "c1"],
            values: &values,
            text: &text,
            reference: 1.0,
            marked: Some((0, 0)),
        });
        assert_eq!(svg.matches("<rect x=").count(), 4);
        assert!(svg.contains("b&lt;") && svg.contains("t &amp; u"));
        assert!(svg.contains(r##"fill="#cccccc""##));
        assert_eq!(svg.matches(r#"stroke-width="3""#).count(), 1);
    }
}
