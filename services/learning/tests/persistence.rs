//! Saved policies: the round trip is exact, and every mismatch is refused by name.

mod common;

use std::path::{Path, PathBuf};

use common::{bits, Corridor};
use learning::{
    train, Algorithm, Cmac, CmacDimension, CmacShape, Learner, MinimaxQ, MinimaxQParams, Policy,
    PolicyError, QLambdaParams, Rng, TrainConfig, UniformOpponent, ValueFunction, WatkinsQLambda,
    ZeroSumQLambda, FORMAT_VERSION,
};

const ENCODING: &str = "corridor-v1";

fn trained() -> ZeroSumQLambda {
    let mut l = ZeroSumQLambda::tabular(8, 3, 3, QLambdaParams::default()).unwrap();
    let config = TrainConfig {
        episodes: 200,
        max_steps: 50,
    };
    train(
        &mut l,
        &mut Corridor,
        &mut UniformOpponent { n_actions: 3 },
        config,
        &mut Rng::seed_from(1),
    )
    .unwrap();
    l
}

fn saved(dir: &Path) -> PathBuf {
    let path = dir.join("policy.json");
    trained().save_policy(&path, ENCODING).unwrap();
    path
}

fn fresh() -> ZeroSumQLambda {
    ZeroSumQLambda::tabular(8, 3, 3, QLambdaParams::default()).unwrap()
}

/// Loads `path` into a fresh learner and returns the refusal.
fn refusal(path: &Path) -> PolicyError {
    fresh().load_policy(path, ENCODING).unwrap_err().error
}

/// Rewrites the file's JSON through `edit`.
fn edit(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn a_tabular_policy_round_trips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let original = trained();
    let path = dir.path().join("policy.json");
    original.save_policy(&path, ENCODING).unwrap();
    let mut loaded = fresh();
    loaded.load_policy(&path, ENCODING).unwrap();
    assert_eq!(
        bits(loaded.values().weights()),
        bits(original.values().weights())
    );
    assert!(original.values().weights().iter().any(|&w| w != 0.0));
    // Same table, same seed: same actions.
    let (mut a, mut b) = (Rng::seed_from(4), Rng::seed_from(4));
    let mut original = original;
    for s in 0..8 {
        assert_eq!(loaded.act(&s, &mut a), original.act(&s, &mut b));
    }
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

#[test]
fn the_file_describes_itself() {
    let dir = tempfile::tempdir().unwrap();
    let path = saved(dir.path());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["format_version"], FORMAT_VERSION);
    assert_eq!(v["algorithm"], "zero_sum_q_lambda");
    assert_eq!(v["encoding"], ENCODING);
    assert_eq!(v["layout"], "tabular");
    assert_eq!(v["n_states"], 8);
    assert_eq!(v["n_actions"], 3);
    assert_eq!(v["n_opponent_actions"], 3);
    assert!(v["checksum"].as_str().unwrap().starts_with("fnv1a64:"));
    assert_eq!(v["values"].as_array().unwrap().len(), 72);
}

#[test]
fn a_cmac_policy_round_trips_exactly() {
    let shape = CmacShape {
        dimensions: vec![CmacDimension {
            lower: -1.0,
            upper: 1.0,
            tiles: 5,
        }],
        n_tilings: 4,
        hash_size: None,
    };
    let make = || {
        MinimaxQ::new(
            Cmac::new(shape.clone(), 2, 2, 0.0).unwrap(),
            MinimaxQParams::default(),
        )
        .unwrap()
    };
    let mut l = make();
    let mut rng = Rng::seed_from(2);
    for i in 0..500 {
        let x = [rng.next_f64() * 2.0 - 1.0];
        let a = l.act(&x, &mut rng);
        let o = rng.below(2);
        // Irrational-looking rewards, to exercise the exact float round trip.
        l.observe(&x, a, o, x[0] * (i as f64).sqrt(), &x, true);
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cmac.json");
    l.save_policy(&path, "line").unwrap();
    let mut back = make();
    back.load_policy(&path, "line").unwrap();
    assert_eq!(bits(back.values().weights()), bits(l.values().weights()));
}

#[test]
fn a_damaged_file_is_refused_as_corrupt() {
    let dir = tempfile::tempdir().unwrap();

    // A changed value: the checksum no longer matches.
    let path = saved(dir.path());
    edit(&path, |v| v["values"][5] = serde_json::json!(0.125));
    let err = refusal(&path);
    assert!(
        matches!(&err, PolicyError::Corrupt { reason } if reason.contains("checksum")),
        "{err}"
    );

    // A truncated file.
    let path = saved(dir.path());
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    assert!(matches!(refusal(&path), PolicyError::Corrupt { .. }));

    // Not text at all.
    std::fs::write(&path, [0xFF, 0xFE, 0x00, 0x9C]).unwrap();
    assert!(matches!(refusal(&path), PolicyError::Corrupt { .. }));

    // A missing field.
    let path = saved(dir.path());
    edit(&path, |v| {
        v.as_object_mut().unwrap().remove("checksum");
    });
    assert!(matches!(refusal(&path), PolicyError::Corrupt { .. }));

    // Values that do not fit the dimensions, with a checksum made to match them.
    let mut p = trained().to_policy(ENCODING);
    p.values.pop();
    let path = dir.path().join("short.json");
    std::fs::write(&path, p.to_json()).unwrap();
    let err = refusal(&path);
    assert!(matches!(err, PolicyError::Corrupt { .. }), "{err}");
}

#[test]
fn another_format_version_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = saved(dir.path());
    edit(&path, |v| v["format_version"] = serde_json::json!(2));
    let err = fresh().load_policy(&path, ENCODING).unwrap_err();
    assert!(matches!(
        err.error,
        PolicyError::FormatVersion {
            found: 2,
            expected: FORMAT_VERSION
        }
    ));
    let message = err.to_string();
    assert!(message.contains("policy.json"), "{message}");
    assert!(
        message.contains("format version 2, this build reads version 1"),
        "{message}"
    );
}

#[test]
fn another_algorithm_is_refused() {
    // A minimax-Q learner of the same dimensions must not take a Zero-Sum Q(lambda) table.
    let dir = tempfile::tempdir().unwrap();
    let path = saved(dir.path());
    let mut other = MinimaxQ::tabular(8, 3, 3, MinimaxQParams::default()).unwrap();
    let err = other.load_policy(&path, ENCODING).unwrap_err().error;
    assert!(matches!(
        err,
        PolicyError::Algorithm {
            found: Algorithm::ZeroSumQLambda,
            expected: Algorithm::MinimaxQ
        }
    ));
    assert_eq!(
        err.to_string(),
        "policy learnt by zero_sum_q_lambda, expected minimax_q"
    );
}

#[test]
fn another_encoding_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = saved(dir.path());
    let err = fresh().load_policy(&path, "corridor-v2").unwrap_err().error;
    assert_eq!(
        err.to_string(),
        "policy uses encoding `corridor-v1`, expected `corridor-v2`"
    );
}

#[test]
fn other_dimensions_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = saved(dir.path());
    let mut more_actions = ZeroSumQLambda::tabular(8, 4, 3, QLambdaParams::default()).unwrap();
    let err = more_actions.load_policy(&path, ENCODING).unwrap_err().error;
    assert!(matches!(
        err,
        PolicyError::Dimension {
            name: "n_actions",
            found: 3,
            expected: 4
        }
    ));
    let mut fewer_states = ZeroSumQLambda::tabular(7, 3, 3, QLambdaParams::default()).unwrap();
    let err = fewer_states.load_policy(&path, ENCODING).unwrap_err().error;
    assert_eq!(err.to_string(), "policy has n_states = 8, expected 7");
    let mut opp = ZeroSumQLambda::tabular(8, 3, 2, QLambdaParams::default()).unwrap();
    let err = opp.load_policy(&path, ENCODING).unwrap_err().error;
    assert!(matches!(
        err,
        PolicyError::Dimension {
            name: "n_opponent_actions",
            ..
        }
    ));
}

#[test]
fn another_layout_is_refused() {
    // A CMAC learner does not take a table, nor a CMAC of another geometry.
    let dir = tempfile::tempdir().unwrap();
    let path = saved(dir.path());
    let shape = |tiles| CmacShape {
        dimensions: vec![CmacDimension {
            lower: 0.0,
            upper: 1.0,
            tiles,
        }],
        n_tilings: 2,
        hash_size: None,
    };
    let cmac = |tiles| {
        ZeroSumQLambda::new(
            Cmac::new(shape(tiles), 3, 3, 0.0).unwrap(),
            QLambdaParams::default(),
        )
        .unwrap()
    };
    let err = cmac(3).load_policy(&path, ENCODING).unwrap_err().error;
    assert!(matches!(err, PolicyError::Layout { .. }), "{err}");

    let other = dir.path().join("cmac.json");
    cmac(3).save_policy(&other, ENCODING).unwrap();
    let err = cmac(4).load_policy(&other, ENCODING).unwrap_err().error;
    assert!(matches!(err, PolicyError::Layout { .. }), "{err}");
    assert!(err.to_string().contains("\"tiles\":3"), "{err}");
}

#[test]
fn a_missing_file_is_an_io_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nowhere.json");
    let err = fresh().load_policy(&path, ENCODING).unwrap_err();
    assert!(matches!(err.error, PolicyError::Io(_)));
    assert!(err.to_string().contains("nowhere.json"));
}

#[test]
fn in_memory_policies_are_checked_too() {
    let policy = trained().to_policy(ENCODING);
    let mut w = WatkinsQLambda::tabular(8, 3, QLambdaParams::default()).unwrap();
    assert!(matches!(
        w.apply_policy(&policy, ENCODING),
        Err(PolicyError::Algorithm { .. })
    ));
    let mut ok = fresh();
    ok.apply_policy(&policy, ENCODING).unwrap();
    assert_eq!(ok.values().weights(), policy.values.as_slice());
    let back = Policy::from_json(&policy.to_json(), &policy.spec()).unwrap();
    assert_eq!(back, policy);
}

#[test]
fn read_tells_what_a_whole_file_holds_and_refuses_a_damaged_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = saved(dir.path());
    let p = Policy::read(&path).unwrap();
    assert_eq!(p.algorithm, Algorithm::ZeroSumQLambda);
    assert_eq!(p.encoding, ENCODING);
    assert_eq!((p.n_states, p.n_actions, p.n_opponent_actions), (8, 3, 3));
    assert_eq!(bits(&p.values), bits(trained().values().weights()));

    edit(&path, |v| v["values"][0] = serde_json::json!(7.0));
    let err = Policy::read(&path).unwrap_err();
    assert!(
        matches!(&err.error, PolicyError::Corrupt { reason } if reason.contains("checksum")),
        "{err}"
    );
    edit(&path, |v| v["format_version"] = serde_json::json!(9));
    assert!(matches!(
        Policy::read(&path).unwrap_err().error,
        PolicyError::FormatVersion { found: 9, .. }
    ));
}
