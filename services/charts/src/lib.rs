//! The workspace's one SVG writer, written by hand (no dependencies): [`line`](mod@line) charts (the
//! training curves of `soccer train`, the figures of `soccer experiment`), [`heat`] maps (the
//! fixed choices of `soccer experiment`) and latency by
//! [`percentile`] (`soccer report`'s `latency.svg`). Every piece of text that goes into a
//! document goes through [`escape`].
//!
//! It knows no soccer: its callers turn their data (rounds, histograms) into points.

pub mod heat;
pub mod line;
pub mod percentile;
pub mod waterfall;

/// `s` as XML character data or attribute value: `&`, `<`, `>`, `"` and `'` as entities,
/// and the control characters XML 1.0 does not allow (below U+0020 except tab) as `?`.
/// (Line feed and carriage return are allowed by XML but would be normalised to spaces in
/// an attribute, and a label has no use for them, so they become `?` too.)
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' => out.push('?'),
            c => out.push(c),
        }
    }
    out
}

/// A µs value as a label: three significant figures down to two decimals.
pub(crate) fn fmt_us(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markup_and_quotes_become_entities_and_control_characters_question_marks() {
        assert_eq!(escape("a < b & c > d"), "a &lt; b &amp; c &gt; d");
        assert_eq!(
            escape(r#"say "hi" 'x'"#),
            "say &quot;hi&quot; &apos;x&apos;"
        );
        assert_eq!(escape("a\tb\nc\u{1}"), "a\tb?c?");
        assert_eq!(escape("Q(λ) − µs"), "Q(λ) − µs");
        assert_eq!(escape(""), "");
    }
}
