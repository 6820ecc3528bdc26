//! A policy trained headless, deployed into the live multi-process stack (`[strategy]
//! policy`, `learn_online`, `save_policy`), and the refusal of policy files that cannot be
//! used. Short runs; they assert behaviour, never a timing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use latency_tests::{serial, soccer_bin, unique_prefix, workspace_root, Cleanup};
use serde_json::Value;

/// `soccer train` for one short round; returns the output folder.
fn trained(dir: &Path) -> PathBuf {
    let out = dir.join("train");
    let o = Command::new(soccer_bin())
        .args([
            "train",
            "--algo",
            "zsq",
            "--opponent",
            "basic",
            "--rounds",
            "1",
        ])
        .args(["--round-minutes", "1", "--seed", "3", "--out"])
        .arg(&out)
        .output()
        .expect("soccer train runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// The default config with the `[strategy]` policy keys replaced.
fn config(dir: &Path, name: &str, policy: &Path, save: Option<&Path>) -> PathBuf {
    let text = std::fs::read_to_string(workspace_root().join("config/stack.toml")).unwrap();
    let mut replaced = 0;
    let text: Vec<String> = text
        .lines()
        .map(|l| {
            let key = l.split('=').next().unwrap_or("").trim();
            let value = match (key, save) {
                ("policy", _) => format!("policy = {:?}", policy.display().to_string()),
                ("learn_online", Some(_)) => "learn_online = true".to_string(),
                ("save_policy", Some(s)) => format!("save_policy = {:?}", s.display().to_string()),
                _ => return l.to_string(),
            };
            replaced += 1;
            value
        })
        .collect();
    assert!(replaced >= 1, "config/stack.toml has a strategy.policy key");
    let path = dir.join(name);
    std::fs::write(&path, text.join("\n")).unwrap();
    path
}

fn run(config: &Path, prefix: &str, out: &Path, seconds: &str) -> Output {
    Command::new(soccer_bin())
        .args([
            "run",
            "--duration",
            seconds,
            "--opponent",
            "basic",
            "--prefix",
            prefix,
        ])
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .output()
        .expect("soccer runs")
}

fn count(v: &Value) -> u64 {
    v.as_object()
        .map(|m| m.values().filter_map(Value::as_u64).sum())
        .unwrap_or(0)
}

#[test]
fn a_trained_policy_plays_the_live_stack_learns_online_and_is_saved() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let policy = trained(dir.path());
    let save_dir = dir.path().join("online");
    std::fs::create_dir(&save_dir).unwrap();
    let save = save_dir.join("policy");
    let cfg = config(dir.path(), "deploy.toml", &policy, Some(&save));
    let prefix = unique_prefix("deploy");
    let _cleanup = Cleanup(prefix.clone());
    let out = dir.path().join("run");
    let o = run(&cfg, &prefix, &out, "12");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let st = &s["strategy"];
    assert_eq!(st["policy"], policy.display().to_string(), "{st}");
    assert_eq!(st["algorithm"], "zsq", "{st}");
    assert_eq!(st["learn_online"], true, "{st}");
    let decisions = st["decisions"].as_u64().unwrap();
    assert!(decisions >= 1, "the policy chose at least once: {st}");
    assert_eq!(count(&st["formations"]), decisions, "{st}");
    assert_eq!(count(&st["defender_positions"]), decisions, "{st}");
    // Online learning updates preallocated tables: strategy's steady state allocates nothing.
    let strategy = s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "strategy")
        .unwrap();
    assert_eq!(strategy["exit_code"], 0, "{strategy}");
    assert_eq!(strategy["steady_allocs"], 0, "{strategy}");
    // What was learnt is saved in the same format, and can be deployed in turn.
    for role in ["helpers", "defender"] {
        let file = save_dir.join(format!("policy.{role}.json"));
        let saved: Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
        assert_eq!(saved["format_version"], 1);
        assert_eq!(saved["algorithm"], "zero_sum_q_lambda");
        assert!(saved["encoding"].as_str().unwrap().ends_with(role));
    }
    assert_eq!(st["saved"].as_array().map(Vec::len), Some(2), "{st}");
}

/// One policy damaged by `damage`: `soccer run` and the strategy process itself refuse it
/// with exit code 2 and one line naming the file, and nothing is started.
fn refused(tag: &str, damage: impl FnOnce(&Path) -> PathBuf, expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    let policy = trained(dir.path());
    let bad_file = damage(&policy);
    let cfg = config(dir.path(), "bad.toml", &policy, None);
    let out = dir.path().join("run");
    let o = run(&cfg, &unique_prefix(tag), &out, "5");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{tag}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{tag}: one line: {err}");
    assert!(err.contains("strategy.policy"), "{tag}: {err}");
    assert!(
        err.contains(&bad_file.display().to_string()),
        "{tag}: names {}: {err}",
        bad_file.display()
    );
    assert!(err.contains(expect), "{tag}: says {expect:?}: {err}");
    assert!(!out.exists(), "{tag}: nothing was started");

    let strategy = soccer_bin().with_file_name("strategy");
    let o = Command::new(strategy)
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(dir.path().join("alone"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{tag}: the service: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{tag}: {err}");
    assert!(
        err.contains(&bad_file.display().to_string()),
        "{tag}: {err}"
    );
}

#[test]
fn a_corrupt_policy_file_is_refused_before_the_stack_starts() {
    let _one = serial();
    refused(
        "corrupt",
        |p| {
            let f = p.join("policy.defender.json");
            let text = std::fs::read_to_string(&f).unwrap();
            std::fs::write(&f, &text[..text.len() / 3]).unwrap();
            f
        },
        "corrupt policy",
    );
    refused(
        "edited",
        |p| {
            let f = p.join("policy.helpers.json");
            let mut v: Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
            // One value changed: the checksum no longer matches.
            let old = v["values"][0].as_f64().unwrap();
            v["values"][0] = (old + 1.0).into();
            std::fs::write(&f, serde_json::to_string(&v).unwrap()).unwrap();
            f
        },
        "checksum mismatch",
    );
}

#[test]
fn a_policy_of_another_version_or_encoding_is_refused() {
    let _one = serial();
    refused(
        "version",
        |p| {
            let f = p.join("policy.helpers.json");
            let mut v: Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
            v["format_version"] = 2.into();
            std::fs::write(&f, serde_json::to_string(&v).unwrap()).unwrap();
            f
        },
        "format version 2",
    );
    refused(
        "encoding",
        |p| {
            // The helpers' table where the defender's belongs: another encoding id (the
            // role is part of it), with a valid checksum.
            let f = p.join("policy.defender.json");
            std::fs::copy(p.join("policy.helpers.json"), &f).unwrap();
            f
        },
        "encoding",
    );
}
