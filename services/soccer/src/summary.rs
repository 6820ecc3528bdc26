//! The run's `summary.json`, built from every process's exit report
//! (`DIR/proc/<name>.json`), the launcher's own evaluation and its supervision record.

use std::path::Path;

use runtime::config::StackConfig;
use serde_json::{json, Value};
use shared_types::GameState;

use crate::evaluate::VisionError;
use crate::launch::{Outcome, Service};

/// What the summary is made of.
pub struct Inputs<'a> {
    /// The run's config.
    pub config: &'a StackConfig,
    /// The report folder.
    pub out: &'a Path,
    /// Wall time from the first start to the last stop.
    pub wall_s: f64,
    /// The services, reaped.
    pub services: &'a [Service],
    /// Vision against truth.
    pub vision_error: VisionError,
    /// The newest game state the launcher saw.
    pub last_game: Option<GameState>,
    /// How supervision ended.
    pub outcome: &'a Outcome,
    /// Files of this stack removed after the stop.
    pub iceoryx2_files_removed: usize,
    /// Files of this stack still there after cleanup.
    pub iceoryx2_files_left: usize,
}

fn read_report(out: &Path, name: &str) -> Value {
    let path = runtime::report::process_report_path(out, name);
    std::fs::read(&path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(Value::Null)
}

fn u(v: &Value, key: &str) -> u64 {
    v.get(key).and_then(Value::as_u64).unwrap_or(0)
}

/// Builds the summary.
pub fn build(i: Inputs<'_>) -> Value {
    let sim = read_report(i.out, "field-sim");
    let vision = read_report(i.out, "vision");
    let strategy = read_report(i.out, "strategy");
    let processes: Vec<Value> = i
        .services
        .iter()
        .map(|s| {
            let r = read_report(i.out, &s.name);
            json!({
                "name": s.name,
                "pid": s.pid,
                "exit_code": s.exit_code,
                "restarts": s.restarts,
                "steady_allocs": r.get("steady_allocs").cloned().unwrap_or(Value::Null),
                "report": !r.is_null(),
            })
        })
        .collect();
    let score = match sim.get("score") {
        Some(s) if s.is_object() => s.clone(),
        _ => {
            let g = i.last_game.unwrap_or_default();
            json!({"us": g.score_us, "them": g.score_them})
        }
    };
    let robots: Vec<Value> = match sim.get("robots").and_then(Value::as_array) {
        Some(list) => list
            .iter()
            .map(|r| {
                let rejected =
                    u(r, "rejected_corrupt") + u(r, "rejected_foreign") + u(r, "rejected_stale");
                json!({
                    "id": u(r, "id"),
                    "accepted": u(r, "accepted"),
                    "rejected": rejected,
                    "watchdog_stops": u(r, "watchdog_stops"),
                    "ttl_stops": u(r, "ttl_stops"),
                    "rejected_corrupt": u(r, "rejected_corrupt"),
                    "rejected_foreign": u(r, "rejected_foreign"),
                    "rejected_stale": u(r, "rejected_stale"),
                    "sessions": u(r, "sessions"),
                })
            })
            .collect(),
        None => Vec::new(),
    };
    let ve = i.vision_error;
    json!({
        "duration_s": (i.wall_s * 1000.0).round() / 1000.0,
        "opponent": i.config.game.opponent.as_str(),
        "team_size": i.config.game.team_size,
        "prefix": i.config.stack.prefix,
        "score": score,
        "processes": processes,
        "frames": {
            "rendered": u(&sim, "frames_rendered"),
            "processed": u(&vision, "frames_processed"),
        },
        "robots": robots,
        "vision_error": {
            "ball_mm_p99": ve.ball_mm_p99,
            "robot_mm_p99": ve.robot_mm_p99,
            "heading_deg_p99": ve.heading_deg_p99,
            "ball_mm_p50": ve.ball_mm_p50,
            "robot_mm_p50": ve.robot_mm_p50,
            "heading_deg_p50": ve.heading_deg_p50,
            "frames_matched": ve.frames_matched,
            "robots_missed": ve.robots_missed,
            "robot_samples": ve.robot_samples,
            "ball_samples": ve.ball_samples,
        },
        "safety_violations": u(&sim, "safety_violations"),
        "match": sim.get("game").cloned().unwrap_or(Value::Null),
        "interrupted": i.outcome.interrupted,
        "failure": i.outcome.failed,
        "stop_ms": i.outcome.stop_ms.map(|ms| (ms * 10.0).round() / 10.0),
        "estop": {
            "latched_at_start": i.outcome.estop_latched_at_start,
            "latched_at_end": runtime::prefix::Latch::new(&i.config.stack.prefix, "soccer").is_set(),
        },
        "restarts": i.services.iter().map(|s| s.restarts).sum::<u32>(),
        "supervisor_events": crate::supervisor::EVENTS_FILE,
        "iceoryx2": {
            "files_removed_at_stop": i.iceoryx2_files_removed,
            "files_left": i.iceoryx2_files_left,
        },
        "strategy": strategy_section(&strategy),
    })
}

/// The formation policy's decisions, from strategy's exit report (`null` without one).
fn strategy_section(report: &Value) -> Value {
    let Some(p) = report.get("policy").filter(|p| p.is_object()) else {
        return Value::Null;
    };
    let mut s = json!({
        "policy": p.get("source").cloned().unwrap_or(Value::Null),
        "algorithm": p.get("algorithm").cloned().unwrap_or(Value::Null),
        "learn_online": p.get("learn_online").cloned().unwrap_or(Value::Null),
        "decisions": u(p, "decisions"),
        "formations": p.get("formations").cloned().unwrap_or(Value::Null),
        "defender_positions": p.get("defender_positions").cloned().unwrap_or(Value::Null),
        "transitions": u(p, "transitions"),
        "saved": p.get("saved").cloned().unwrap_or(Value::Null),
    });
    if let (Some(e), Some(obj)) = (p.get("save_error"), s.as_object_mut()) {
        obj.insert("save_error".into(), e.clone());
    }
    s
}

/// Prints the score and a short summary.
pub fn print(s: &Value, out: &Path) {
    let g = |p: &str| s.pointer(p).cloned().unwrap_or(Value::Null);
    println!(
        "score: us {} - {} them   ({} opponent, {:.1} s)",
        g("/score/us"),
        g("/score/them"),
        g("/opponent").as_str().unwrap_or("?"),
        g("/duration_s").as_f64().unwrap_or(0.0)
    );
    println!(
        "frames: {} rendered, {} processed by vision",
        g("/frames/rendered"),
        g("/frames/processed")
    );
    println!(
        "vision error p99: ball {:.1} mm, robots {:.1} mm, heading {:.1} deg",
        g("/vision_error/ball_mm_p99").as_f64().unwrap_or(0.0),
        g("/vision_error/robot_mm_p99").as_f64().unwrap_or(0.0),
        g("/vision_error/heading_deg_p99").as_f64().unwrap_or(0.0)
    );
    if let Some(robots) = s.get("robots").and_then(Value::as_array) {
        for r in robots {
            println!(
                "robot {}: {} frames accepted, {} rejected, {} watchdog stops",
                r["id"], r["accepted"], r["rejected"], r["watchdog_stops"]
            );
        }
    }
    if let Some(ps) = s.get("processes").and_then(Value::as_array) {
        for p in ps {
            let steady = match &p["steady_allocs"] {
                Value::Null => "NOT MEASURED (never reached its steady state)".to_string(),
                v => v.to_string(),
            };
            println!(
                "process {:<10} pid {:<7} exit {:<4} steady allocations {steady}",
                p["name"].as_str().unwrap_or("?"),
                p["pid"],
                p["exit_code"],
            );
        }
    }
    if let Some(st) = s.get("strategy").filter(|v| v.is_object()) {
        let n = |p: &str| st.pointer(p).and_then(Value::as_u64).unwrap_or(0);
        println!(
            "strategy: policy {}, {} decisions: formations attack {} / normal {} / defense {}, defender left {} / middle {} / right {}",
            st["policy"].as_str().unwrap_or("built-in"),
            n("/decisions"),
            n("/formations/attack"),
            n("/formations/normal"),
            n("/formations/defense"),
            n("/defender_positions/left"),
            n("/defender_positions/middle"),
            n("/defender_positions/right"),
        );
    }
    println!("safety violations: {}", g("/safety_violations"));
    if let Some(ms) = s.get("stop_ms").and_then(Value::as_f64) {
        println!("stopped in {ms:.0} ms");
    }
    if g("/estop/latched_at_end") == true {
        println!(
            "EMERGENCY STOP LATCHED: the robots stay stopped at the next start until `soccer estop --release`"
        );
    }
    if let Some(f) = s.get("failure").and_then(Value::as_str) {
        println!("FAILED: {f}");
    }
    println!("summary: {}", out.join("summary.json").display());
}
