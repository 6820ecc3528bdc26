//! A learnt policy in the live stack: the `[strategy]` keys `policy`, `learn_online` and
//! `save_policy` of the config turned into a [`FormationPolicy`], checked before anything
//! starts, and what was learnt written back at the end.
//!
//! * `policy` empty: the built-in choice of `formation` and `defender_position` ([`built_in`];
//!   by default [`Choice::DEFAULT`], normal formation, middle defender), as a fixed policy
//!   that still counts its decision points.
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
use shared_types::reports::{ByDefenderPosition, ByFormation, PolicyReport};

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

/// `[strategy] formation` and `defender_position`: the choice without a policy.
pub fn built_in(cfg: &StackConfig) -> Choice {
    use runtime::config::{DefenderName, FormationName};
    use shared_types::{DefenderPosition, Formation};
    Choice {
        formation: match cfg.strategy.formation {
            FormationName::Attack => Formation::Attack,
            FormationName::Normal => Formation::Normal,
            FormationName::Defense => Formation::Defense,
        },
        defender: match cfg.strategy.defender_position {
            DefenderName::Left => DefenderPosition::Left,
            DefenderName::Middle => DefenderPosition::Middle,
            DefenderName::Right => DefenderPosition::Right,
        },
    }
}

/// The policy the config names (see the module docs).
pub fn load(cfg: &StackConfig) -> Result<FormationPolicy, DeployError> {
    let s = &cfg.strategy;
    if s.policy.as_os_str().is_empty() {
        return Ok(FormationPolicy::fixed(cfg.geometry(), built_in(cfg)));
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
) -> PolicyReport {
    let s = policy.stats();
    let source = &cfg.strategy.policy;
    let (saved, save_error) = match saved {
        Ok(files) if files.is_empty() => (None, None),
        Ok(files) => (
            Some(files.iter().map(|p| p.display().to_string()).collect()),
            None,
        ),
        Err(e) => (None, Some(e.clone())),
    };
    PolicyReport {
        source: (!source.as_os_str().is_empty()).then(|| source.display().to_string()),
        algorithm: policy.algo().map(|a| a.name().to_string()),
        learn_online: cfg.strategy.learn_online,
        decisions: s.decisions,
        transitions: s.transitions,
        attacker_changes: s.attacker_changes,
        formations: ByFormation {
            attack: s.formations[0],
            normal: s.formations[1],
            defense: s.formations[2],
        },
        defender_positions: ByDefenderPosition {
            left: s.defender_positions[0],
            middle: s.defender_positions[1],
            right: s.defender_positions[2],
        },
        saved,
        save_error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::Algorithm;
    use shared_types::{DetectedBall, Detections, GamePhase, GameState};

    fn config() -> StackConfig {
        let file = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/stack.toml"
        ));
        let text = std::fs::read_to_string(file).unwrap();
        StackConfig::parse(file, &text).unwrap()
    }

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("deploy-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn no_policy_is_the_built_in_choice() {
        let p = load(&config()).unwrap();
        assert_eq!(p.algo(), None);
        assert_eq!(p.choice(), Choice::DEFAULT);
        let r = report(&config(), &p, &Ok(Vec::new()));
        assert_eq!(r.source, None);
        assert_eq!(r.algorithm, None);
        assert!(!r.learn_online);
    }

    #[test]
    fn what_is_saved_loads_again_and_is_owner_only() {
        use std::os::unix::fs::PermissionsExt;
        let dir = temp("save");
        let mut p = FormationPolicy::learning(
            shared_types::FieldGeometry::FIVE_A_SIDE,
            Algorithm::WatkinsQLambda,
            &LearnParams::default(),
            PolicyOptions::default(),
        )
        .unwrap();
        let det = Detections {
            ball: DetectedBall {
                valid: 1,
                ..DetectedBall::default()
            },
            calibrated: 1,
            ..Detections::default()
        };
        let game = GameState {
            phase: GamePhase::Play as u8,
            ..GameState::default()
        };
        let mut a = crate::assignment::Assignment::empty(
            shared_types::Formation::Normal,
            shared_types::DefenderPosition::Middle,
        );
        a.attacker = Some(1);
        p.on_frame(&det, &game, &a);
        a.attacker = Some(2);
        p.on_frame(&det, &game, &a);
        let files = save(&p, &dir.join("online")).unwrap();
        assert_eq!(files.len(), 2);
        for f in &files {
            let mode = std::fs::metadata(f).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "{}", f.display());
        }
        let mut cfg = config();
        cfg.strategy.policy = dir.join("online");
        let q = load(&cfg).unwrap();
        assert_eq!(q.algo(), Some(Algorithm::WatkinsQLambda));
        assert_eq!(q.policy_json(), p.policy_json());
        // Frozen unless asked to learn.
        assert!(!options(&cfg).learn);
        cfg.strategy.learn_online = true;
        assert!(options(&cfg).learn && options(&cfg).explore);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn errors_are_one_line_naming_the_key_and_the_file() {
        let dir = temp("errors");
        let mut cfg = config();
        cfg.strategy.policy = dir.join("missing");
        let e = check(&cfg).unwrap_err().to_string();
        assert!(e.starts_with("strategy.policy: policy file `"), "{e}");
        assert!(e.contains("missing.helpers.json"), "{e}");
        assert!(!e.contains('\n'), "{e}");

        let p = FormationPolicy::learning(
            cfg.geometry(),
            Algorithm::ZeroSumQLambda,
            &LearnParams::default(),
            PolicyOptions::default(),
        )
        .unwrap();
        save(&p, &dir.join("ok")).unwrap();
        cfg.strategy.policy = dir.join("ok");
        cfg.strategy.learn_online = true;
        cfg.strategy.save_policy = dir.join("no-such-folder").join("p");
        let e = check(&cfg).unwrap_err().to_string();
        assert!(e.starts_with("strategy.save_policy: "), "{e}");
        assert!(e.contains("no-such-folder"), "{e}");
        cfg.strategy.save_policy = dir.join("p");
        check(&cfg).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
