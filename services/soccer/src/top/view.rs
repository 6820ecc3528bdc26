//! What one frame shows ([`View`]) and its text ([`render`]), pure.

use std::fmt::Write as _;
use std::path::PathBuf;

use shared_types::{ControlMode, GamePhase, LinkState};

/// Everything one frame shows.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// The stack prefix.
    pub prefix: String,
    /// The run's report folder.
    pub dir: PathBuf,
    /// The referee's state, if one arrived.
    pub game: Option<GameView>,
    /// Control's status, if one arrived.
    pub control: Option<ControlView>,
    /// One row per process rate.
    pub processes: Vec<ProcessRow>,
    /// One row per hop with a log, in pipeline order.
    pub hops: Vec<HopRow>,
    /// One row per robot.
    pub robots: Vec<RobotRow>,
}

/// The referee's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GameView {
    /// Match clock.
    pub clock_ms: u64,
    /// Phase.
    pub phase: GamePhase,
    /// Goals for us.
    pub us: u32,
    /// Goals for them.
    pub them: u32,
}

/// Control's status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlView {
    /// Mode.
    pub mode: ControlMode,
    /// Bit i: robot i in play.
    pub in_play_mask: u8,
    /// Bit i: robot i's link up.
    pub link_up_mask: u8,
}

/// One process rate.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessRow {
    /// Process name.
    pub name: String,
    /// Per second, if known.
    pub rate_per_s: Option<f64>,
    /// What the rate counts.
    pub counted: &'static str,
    /// Loop overruns in the newest logged second, if the process logs a loop.
    pub overruns: Option<u64>,
    /// Overruns since start, where the process publishes them.
    pub overruns_total: Option<u64>,
}

/// One hop's newest interval.
#[derive(Debug, Clone, PartialEq)]
pub struct HopRow {
    /// Hop name.
    pub name: String,
    /// Median, ns (`None` when the interval is empty).
    pub p50_ns: Option<u64>,
    /// 99th percentile, ns.
    pub p99_ns: Option<u64>,
    /// Samples in the interval.
    pub count: u64,
    /// The newest interval is more than a few seconds old (its process stopped logging).
    pub stale: bool,
}

/// One robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRow {
    /// Robot id.
    pub id: u8,
    /// Its transmitter's link state, if one arrived.
    pub link: Option<LinkState>,
    /// SRP frames written per second.
    pub frames_per_s: Option<f64>,
    /// Frames the firmware accepted.
    pub accepted: Option<u64>,
    /// Frames the firmware rejected (corrupt, foreign, stale).
    pub rejected: Option<u64>,
    /// Watchdog stops.
    pub watchdog_stops: Option<u64>,
}

fn link_name(s: LinkState) -> &'static str {
    match s {
        LinkState::Disconnected => "disconnected",
        LinkState::Connecting => "connecting",
        LinkState::Connected => "connected",
        LinkState::Lost => "lost",
        LinkState::Backoff => "backoff",
    }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_else(|| "-".into())
}

fn opt_rate(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.1}")).unwrap_or_else(|| "-".into())
}

fn opt_us(ns: Option<u64>) -> String {
    ns.map(|v| format!("{:.1}", v as f64 / 1000.0))
        .unwrap_or_else(|| "-".into())
}

/// The frame's text: plain lines of at most 100 columns (the report folder's line aside).
pub fn render(v: &View) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "soccer top  stack {:?}  report {}",
        v.prefix,
        v.dir.display()
    );
    match &v.game {
        Some(g) => {
            let tenths = g.clock_ms / 100;
            let _ = write!(
                s,
                "match {}:{:02}.{}  phase {}  score: us {} - {} them",
                tenths / 600,
                tenths / 10 % 60,
                tenths % 10,
                GamePhase::name(g.phase),
                g.us,
                g.them
            );
        }
        None => s.push_str("match -  phase -  score: -"),
    }
    if let Some(c) = &v.control {
        let _ = write!(
            s,
            "  control {} ({} in play, {} links up)",
            ControlMode::name(c.mode),
            c.in_play_mask.count_ones(),
            c.link_up_mask.count_ones()
        );
    }
    s.push_str("\n\n");

    let _ = writeln!(
        s,
        "{:<12} {:>8}  {:<15} {:>13} {:>14}",
        "process", "rate/s", "counting", "overruns/s", "overruns total"
    );
    for p in &v.processes {
        let _ = writeln!(
            s,
            "{:<12} {:>8}  {:<15} {:>13} {:>14}",
            p.name,
            opt_rate(p.rate_per_s),
            p.counted,
            opt(p.overruns),
            opt(p.overruns_total)
        );
    }
    s.push('\n');

    let _ = writeln!(
        s,
        "{:<20} {:>10} {:>10} {:>7}",
        "hop", "p50 µs", "p99 µs", "count"
    );
    if v.hops.is_empty() {
        s.push_str("(no latency intervals logged yet)\n");
    }
    for h in &v.hops {
        let _ = writeln!(
            s,
            "{:<20} {:>10} {:>10} {:>7}{}",
            h.name,
            opt_us(h.p50_ns),
            opt_us(h.p99_ns),
            h.count,
            if h.stale { "  (stale)" } else { "" }
        );
    }
    s.push('\n');

    let _ = writeln!(
        s,
        "{:<6} {:<13} {:>9} {:>10} {:>9} {:>15}",
        "robot", "link", "frames/s", "accepted", "rejected", "watchdog stops"
    );
    for r in &v.robots {
        let _ = writeln!(
            s,
            "{:<6} {:<13} {:>9} {:>10} {:>9} {:>15}",
            r.id,
            r.link.map(link_name).unwrap_or("-"),
            opt_rate(r.frames_per_s),
            opt(r.accepted),
            opt(r.rejected),
            opt(r.watchdog_stops)
        );
    }
    s
}
