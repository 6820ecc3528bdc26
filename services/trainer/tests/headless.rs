//! Headless matches and `soccer train`: determinism, the files written, argument errors, and
//! `rule-based` beating `basic`. Run in release (`cargo test --release -p trainer`): the
//! matches are simulated minutes.

use std::path::Path;
use std::process::Command;

use field_sim::opponents::OpponentKind;
use trainer::headless::{play_round, round_seed, OurTeam, RoundConfig, VisionModel};
use trainer::stats::mean_ci95;

const TRAINER: &str = env!("CARGO_BIN_EXE_soccer-trainer");

fn train(out: &Path, seed: u64) -> std::process::Output {
    Command::new(TRAINER)
        .args([
            "train",
            "--algo",
            "zsq",
            "--opponent",
            "basic",
            "--rounds",
            "2",
        ])
        .args([
            "--round-minutes",
            "0.5",
            "--seed",
            &seed.to_string(),
            "--out",
        ])
        .arg(out)
        .output()
        .expect("soccer runs")
}

#[test]
fn train_writes_its_files_and_the_same_seed_gives_the_same_scores() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for d in [&a, &b] {
        let o = train(d, 7);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in [
        "scores.csv",
        "curve.svg",
        "summary.json",
        "policy.helpers.json",
        "policy.defender.json",
    ] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    let scores = std::fs::read_to_string(a.join("scores.csv")).unwrap();
    assert_eq!(scores.lines().next(), Some("round,goals_for,goals_against"));
    assert_eq!(scores.lines().count(), 3);
    assert_eq!(
        scores,
        std::fs::read_to_string(b.join("scores.csv")).unwrap()
    );
    // The tables too, bit for bit.
    for f in ["policy.helpers.json", "policy.defender.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let policy = std::fs::read_to_string(a.join("policy.helpers.json")).unwrap();
    assert!(
        policy.contains("\"encoding\":\"hwang-6x9-v1"),
        "{policy:.200}"
    );
    assert!(policy.contains("\"algorithm\":\"zero_sum_q_lambda\""));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert!(summary["sim_speedup"].as_f64().unwrap() > 0.0);
    assert!(summary["sim_seconds"].as_f64().unwrap() >= 60.0);
    assert_eq!(summary["rounds"], 2);
    assert_eq!(
        (summary["state"].as_str(), summary["min_over"].as_str()),
        (Some("table"), Some("observed"))
    );
    assert!(policy.contains("\"min_over\":\"observed\""));
    let c = &summary["coverage"]["helpers"];
    assert_eq!(c["rows"], 864);
    assert_eq!(c["entries"], 864 * 3 * 17);
    let visited = c["rows_visited"].as_u64().unwrap();
    assert!(visited > 0 && visited < 864, "{c}");
    assert!(c["visits_per_visited_row"]["mean"].as_f64().unwrap() >= 1.0);
    assert!(summary["coverage"]["defender"].is_object());
    let svg = std::fs::read_to_string(a.join("curve.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("goals for"));
}

#[test]
fn train_with_the_tile_coder_records_it_in_the_policy_and_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tiles");
    let o = Command::new(TRAINER)
        .args([
            "train",
            "--state",
            "tiles",
            "--min-over",
            "all",
            "--algo",
            "minimaxq",
        ])
        .args([
            "--opponent",
            "basic",
            "--rounds",
            "1",
            "--round-minutes",
            "0.5",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let policy = std::fs::read_to_string(out.join("policy.defender.json")).unwrap();
    assert!(
        policy.contains("\"encoding\":\"hwang-tiles-v1"),
        "{policy:.200}"
    );
    assert!(policy.contains("\"layout\":{\"cmac\""), "{policy:.300}");
    assert!(!policy.contains("min_over"), "the plain min is not written");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["state"], "tiles");
    assert_eq!(summary["min_over"], "all");
    let c = &summary["coverage"]["defender"];
    assert_eq!(c["rows"], 8 * 10 * 7 * 3 * 9);
    // Every update visits one tile per tiling.
    let visits =
        c["visits_per_visited_row"]["mean"].as_f64().unwrap() * c["rows_visited"].as_f64().unwrap();
    let transitions = summary["learner"]["transitions"].as_f64().unwrap();
    assert!(
        (visits - 8.0 * transitions).abs() < 1e-6,
        "{visits} {transitions}"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("coverage (helpers)") && stdout.contains("tiles"),
        "{stdout}"
    );
}

#[test]
fn train_refuses_bad_arguments_and_has_help() {
    let o = Command::new(TRAINER)
        .args([
            "train",
            "--algo",
            "sarsa",
            "--opponent",
            "basic",
            "--rounds",
            "1",
            "--out",
            "x",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    for v in ["sarsa", "zsq", "qlambda", "minimaxq"] {
        assert!(err.contains(v), "{err}");
    }
    let o = Command::new(TRAINER)
        .args([
            "train",
            "--algo",
            "zsq",
            "--opponent",
            "lingo",
            "--rounds",
            "1",
            "--out",
            "x",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("rule-based"));
    let o = Command::new(TRAINER)
        .args([
            "train",
            "--algo",
            "zsq",
            "--opponent",
            "basic",
            "--rounds",
            "0",
            "--out",
            "x",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = Command::new(TRAINER)
        .args(["train", "--help"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(
        help.contains("--round-minutes") && help.contains("--seed"),
        "{help}"
    );
    for v in ["--state", "tiles", "--min-over", "observed"] {
        assert!(help.contains(v), "{v}: {help}");
    }
    let o = Command::new(TRAINER)
        .args(["experiment", "--help"])
        .output()
        .unwrap();
    assert!(o.status.success());
}

/// `rule-based` beats `basic` (the paper's rule-based strategy beat Lingo): over 10 seeds,
/// each a round with `rule-based` as the opponent of a `basic` team on our side and one with
/// the sides swapped, the 95 % interval of the goal difference per round lies above 0.
#[test]
fn rule_based_beats_basic() {
    let minutes = 5.0;
    let mut per_seed = Vec::new();
    let (mut rule, mut basic) = (0, 0);
    for seed in 1..=10u64 {
        let cfg = |opponent| RoundConfig {
            vision: VisionModel::PERFECT,
            ..RoundConfig::new(opponent, minutes, round_seed(seed, 0))
        };
        let a = play_round(
            &cfg(OpponentKind::RuleBased),
            OurTeam::Builtin(OpponentKind::Basic),
            &mut |_| {},
        )
        .unwrap();
        let b = play_round(
            &cfg(OpponentKind::Basic),
            OurTeam::Builtin(OpponentKind::RuleBased),
            &mut |_| {},
        )
        .unwrap();
        let (r, k) = (a.goals_against + b.goals_for, a.goals_for + b.goals_against);
        rule += r;
        basic += k;
        per_seed.push((r as f64 - k as f64) / 2.0);
    }
    let (mean, half) = mean_ci95(&per_seed);
    println!(
        "rule-based : basic = {rule} : {basic} over 20 rounds of {minutes} min; goal difference per round {mean:.2} ± {half:.2}"
    );
    assert!(mean - half > 0.0, "{mean} ± {half}: {per_seed:?}");
}
