//! The campaign's report: `DIR/faults.json` (typed, read back by tests and tools), the
//! table printed at the end and `DIR/faults.md`.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::grade::{Limits, Verdict};

/// The whole campaign's report, `DIR/faults.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Every scenario ran and passed.
    pub passed: bool,
    /// Each scenario's verdict.
    pub scenarios: Vec<Verdict>,
    /// A report or log of the run is missing or cut short.
    pub data_lost: bool,
    /// What is missing.
    pub data_problems: Vec<String>,
    /// The limits the scenarios were judged by.
    pub limits: Limits,
    /// Where the limits come from.
    pub limits_note: String,
    /// Scenarios not run (the run broke).
    pub not_run: Vec<String>,
    /// Why the run broke.
    pub failure: Option<String>,
    /// Stopped by Ctrl-C.
    pub interrupted: bool,
    /// The opposing team.
    pub opponent: String,
    /// The supervision settings.
    pub supervision: SupervisionNote,
    /// Fresh stacks started because one was not in steady play after a scenario.
    pub fresh_stacks: u32,
    /// Wall time, s.
    pub wall_s: f64,
}

/// The supervision settings the campaign ran with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SupervisionNote {
    /// Restarts allowed in the window.
    pub max_restarts: u32,
    /// The window, s.
    pub within_s: f64,
    /// The hang timeout, ms.
    pub hang_timeout_ms: f64,
    /// Control's hand-back.
    pub handback_commands: u32,
    /// Where `max_restarts` comes from.
    pub note: String,
}

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.1}"))
}

/// The table printed at the end.
pub(super) fn table(report: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<20} {:>3}/{:>3}/{:>3} {:>9} {:>9} {:>10} {:>10} {:>8} {:>6} {:>5}  result",
        "scenario",
        "inj",
        "det",
        "rec",
        "detect50",
        "detectMax",
        "recover50",
        "recoverMax",
        "staleMs",
        "lost",
        "viol"
    );
    for v in &report.scenarios {
        let _ = writeln!(
            s,
            "{:<20} {:>3}/{:>3}/{:>3} {:>9} {:>9} {:>10} {:>10} {:>8} {:>6} {:>5}  {}",
            v.name,
            v.injected,
            v.detected,
            v.recovered,
            num(v.detect_ms.p50),
            num(v.detect_ms.max),
            num(v.recover_ms.p50),
            num(v.recover_ms.max),
            num(Some(v.stale_drive_ms_max)),
            v.commands_lost,
            v.safety_violations,
            if v.passed {
                "passed".to_string()
            } else {
                format!("FAILED: {}", v.why_failed.join("; "))
            }
        );
    }
    let _ = writeln!(
        s,
        "data lost: {}   fresh stacks: {}   passed: {}",
        report.data_lost, report.fresh_stacks, report.passed
    );
    s
}

pub(super) fn markdown(report: &Report) -> String {
    let mut s = String::from("# Fault campaign\n\n");
    let _ = writeln!(
        s,
        "Passed: **{}**. Opponent `{}`, {} s, {} fresh stack(s). Times in ms: detect from injection, recover from the fault's end, replace from the stall.\n",
        report.passed, report.opponent, report.wall_s, report.fresh_stacks
    );
    s.push_str("| scenario | fault | target | injected | detected | recovered | detect p50 / max | recover p50 / max | replace max | stale drive max | commands lost | safety violations | control took over | passed |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n");
    for v in &report.scenarios {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} / {} | {} / {} | {} | {} | {} | {} | {} | {} |",
            v.name,
            v.fault,
            v.target,
            v.injected,
            v.detected,
            v.recovered,
            num(v.detect_ms.p50),
            num(v.detect_ms.max),
            num(v.recover_ms.p50),
            num(v.recover_ms.max),
            num(v.replace_ms.max),
            num(Some(v.stale_drive_ms_max)),
            v.commands_lost,
            v.safety_violations,
            if v.control_took_over { "yes" } else { "no" },
            if v.passed { "yes" } else { "**no**" }
        );
    }
    let mut notes: Vec<String> = report
        .scenarios
        .iter()
        .flat_map(|v| {
            v.why_failed
                .iter()
                .map(move |w| format!("- {}: {w}", v.name))
        })
        .collect();
    notes.extend(report.data_problems.iter().map(|p| format!("- data: {p}")));
    if !notes.is_empty() {
        s.push_str("\n## Failures\n\n");
        s.push_str(&notes.join("\n"));
        s.push('\n');
    }
    s
}
