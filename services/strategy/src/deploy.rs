//! A learnt policy in the live stack: the `[strategy]` keys `policy`, `learn_online` and
//! `save_policy` of the config turned into a [`FormationPolicy`], checked before anything
//! starts, and what was learnt written back at the end.
//!
//! * `policy` empty: the built-in choice, [`Choice::DEFAULT`] (normal formation, middle
//!   defender), as a fixed policy that still counts its decision points.
//! * `policy` set: the two files of [`policy_paths`], loaded by
//!   [`FormationPolicy::from_saved`]; a missing, unreadable or corrupt file, one of another
//!   format version, of another algorithm than its partner, of another encoding or of the
//!   other role is refused with the file named ([`DeployError`]). Without `learn_online` the
//!   policy plays greedily (ties broken by the seeded draw) and learns nothing; with it, it
//!   explores ε-greedily and updates its tables in place with [`LearnParams::default`] (the
//!   tables are preallocated: nothing allocates per frame).
//! * `save_policy`: at the end, both tables are written with
//!   [`runtime::report::write_atomic`] (temporary file, fsync, rename, owner-only).
//!
//! `soccer run` calls [`check`] before it spawns anything, and the strategy process calls
//! [`load`] before it opens its ports; both exit with code 2 on an error.

use std::path::{Path, PathBuf};

use learning::PolicyFileError;
use runtime::config::StackConfig;

use crate::learned::{
    policy_paths, Choice, FormationPolicy, LearnParams, LearnerRole, PolicyOptions, Rewards,
};

/// Why the configured policy cannot be used. `Display` is one line naming the key and the
/// file.
#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    /// `strategy.policy` names files that cannot be loaded.
    #[error("strategy.policy: {}", one_line(&.0.to_string()))]
    Policy(#[from] PolicyFileError),
    /// `strategy.save_policy` names a place that cannot be written.
    #[error("strategy.save_policy: {}: {reason}", path.display())]
    SaveTarget {
        /// The file that would be written.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The options the config asks for: greedy and frozen, or exploring and learning; the
/// paper's rewards; the match seed for the draws.
pub fn options(cfg: &StackConfig) -> PolicyOptions {
    let learn = cfg.strategy.learn_online;
    PolicyOptions {
        learn,
        explore: learn,
        rewards: Rewards::PAPER,
        seed: cfg.game.seed,
    }
}

/// The policy the config names (see the module docs).
pub fn load(cfg: &StackConfig) -> Result<FormationPolicy, DeployError> {
    let s = &cfg.strategy;
    if s.policy.as_os_str().is_empty() {
        return Ok(FormationPolicy::fixed(cfg.geometry(), Choice::DEFAULT));
    }
    Ok(FormationPolicy::from_saved(
        cfg.geometry(),
        &s.policy,
        &LearnParams::default(),
        options(cfg),
    )?)
}

/// Everything [`load`] checks, and that `save_policy`'s folder exists.
pub fn check(cfg: &StackConfig) -> Result<(), DeployError> {
    load(cfg)?;
    let save = &cfg.strategy.save_policy;
    if !save.as_os_str().is_empty() {
        for path in policy_paths(save) {
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            if !dir.is_dir() {
                return Err(DeployError::SaveTarget {
                    path,
                    reason: format!("folder {} does not exist", dir.display()),
                });
            }
        }
    }
    Ok(())
}

/// Writes both tables of `policy` to [`policy_paths`]`(base)`, each atomically; returns the
/// files written (none for a fixed policy).
pub fn save(policy: &FormationPolicy, base: &Path) -> std::io::Result<Vec<PathBuf>> {
    let paths = policy_paths(base);
    let mut written = Vec::new();
    for (role, json) in policy.policy_json() {
        let path = &paths[match role {
            LearnerRole::Helpers => 0,
            LearnerRole::Defender => 1,
        }];
        runtime::report::write_atomic(path, json.as_bytes()).map_err(|e| {
            std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
        })?;
        written.push(path.clone());
    }
    Ok(written)
}

/// The exit report's `policy` object: where the policy came from, how it played, and what
/// its decisions were.
pub fn report(
    cfg: &StackConfig,
    policy: &FormationPolicy,
    saved: &Result<Vec<PathBuf>, String>,
) -> serde_json::Value {
    let s = policy.stats();
    let source = &cfg.strategy.policy;
    let mut v = serde_json::json!({
        "source": if source.as_os_str().is_empty() {
            serde_json::Value::Null
        } else {
            source.display().to_string().into()
        },
        "algorithm": policy.algo().map(|a| a.name()),
        "learn_online": cfg.strategy.learn_online,
        "decisions": s.decisions,
        "transitions": s.transitions,
        "attacker_changes": s.attacker_changes,
        "formations": {
            "attack": s.formations[0], "normal": s.formations[1], "defense": s.formations[2],
        },
        "defender_positions": {
            "left": s.defender_positions[0],
            "middle": s.defender_positions[1],
            "right": s.defender_positions[2],
        },
    });
    if let Some(obj) = v.as_object_mut() {
        match saved {
            Ok(files) if files.is_empty() => {
                obj.insert("saved".into(), serde_json::Value::Null);
            }
            Ok(files) => {
                let files: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
                obj.insert("saved".into(), files.into());
            }
            Err(e) => {
                obj.insert("saved".into(), serde_json::Value::Null);
                obj.insert("save_error".into(), e.clone().into());
            }
        }
    }
    v
}
