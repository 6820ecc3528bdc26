//! Saved policies: a versioned, self-describing JSON file with a checksum.
//!
//! ```json
//! {"format_version":1,"algorithm":"zero_sum_q_lambda","encoding":"<caller's id>",
//!  "layout":"tabular","n_states":54,"n_actions":3,"n_opponent_actions":16,
//!  "checksum":"fnv1a64:…","values":[…]}
//! ```
//!
//! A learner whose `min` runs over the opponent actions observed in each state
//! ([`MinOver::Observed`]) also stores `"min_over":"observed"` (after `n_opponent_actions`)
//! and its visit counts, `"visits":[…]` (after `values`, in the same order); a policy of
//! the plain rule has neither field, so its file is what it was before they existed.
//!
//! `values` are the value function's weights in its own order
//! ([`ValueFunction::weights`](crate::ValueFunction::weights)). `encoding` is an opaque id
//! chosen by the caller for its state and action encoding: this crate only compares it. The
//! checksum (FNV-1a, 64 bits) covers every other field, the values bit for bit, so an edited
//! or damaged file is refused rather than loaded with a wrong number. Floats are written in
//! shortest round-trip form and parsed back exactly.
//!
//! Loading refuses, with a typed error naming what differs: unreadable or corrupt files, a
//! different `format_version`, a different algorithm, a different encoding, a different
//! layout (table vs CMAC, or another CMAC geometry), or different dimensions.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::learner::Algorithm;
use crate::observed::MinOver;
use crate::value::Layout;

/// The policy file format this crate writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// What a policy is for: everything but the values.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicySpec {
    /// The learning rule.
    pub algorithm: Algorithm,
    /// Which opponent actions its `min` runs over.
    pub min_over: MinOver,
    /// The caller's id for its state and action encoding.
    pub encoding: String,
    /// How the value function's rows are laid out.
    pub layout: Layout,
    /// Rows of the value function (states of a table, tiles of a CMAC).
    pub n_states: usize,
    /// Own actions.
    pub n_actions: usize,
    /// Opponent actions (1 for a policy of `Q(s, a)`).
    pub n_opponent_actions: usize,
}

/// A learnt value function with what it takes to load it safely.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// [`FORMAT_VERSION`] when written by this crate.
    pub format_version: u32,
    /// The learning rule.
    pub algorithm: Algorithm,
    /// Which opponent actions its `min` runs over.
    pub min_over: MinOver,
    /// The caller's id for its state and action encoding.
    pub encoding: String,
    /// How the value function's rows are laid out.
    pub layout: Layout,
    /// Rows of the value function (states of a table, tiles of a CMAC).
    pub n_states: usize,
    /// Own actions.
    pub n_actions: usize,
    /// Opponent actions.
    pub n_opponent_actions: usize,
    /// `n_states * n_actions * n_opponent_actions` weights, row-major.
    pub values: Vec<f64>,
    /// The direct updates of each weight, in the same order (required with
    /// [`MinOver::Observed`], whose `min` depends on them).
    pub visits: Option<Vec<u32>>,
}

/// The file form of a [`Policy`].
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StoredPolicy {
    format_version: u32,
    algorithm: Algorithm,
    encoding: String,
    layout: Layout,
    n_states: usize,
    n_actions: usize,
    n_opponent_actions: usize,
    #[serde(default, skip_serializing_if = "is_all")]
    min_over: MinOver,
    checksum: String,
    values: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    visits: Option<Vec<u32>>,
}

fn is_all(m: &MinOver) -> bool {
    *m == MinOver::All
}

/// Why a policy was refused.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The file could not be read or written.
    #[error("cannot access the file: {0}")]
    Io(#[from] std::io::Error),
    /// The content is damaged: not JSON, missing or malformed fields, a checksum mismatch,
    /// or values that do not fit the dimensions.
    #[error("corrupt policy: {reason}")]
    Corrupt {
        /// What is wrong.
        reason: String,
    },
    /// Written in another version of the format.
    #[error("policy format version {found}, this build reads version {expected}")]
    FormatVersion {
        /// The file's version.
        found: u64,
        /// [`FORMAT_VERSION`].
        expected: u32,
    },
    /// Learnt by another algorithm.
    #[error(
        "policy learnt by {}, expected {}",
        .found.policy_name(),
        .expected.policy_name()
    )]
    Algorithm {
        /// The policy's algorithm.
        found: Algorithm,
        /// The caller's.
        expected: Algorithm,
    },
    /// Learnt with another opponent set in its `min`.
    #[error("policy takes its min over {found} opponent actions, expected {expected}")]
    MinOver {
        /// The policy's.
        found: MinOver,
        /// The caller's.
        expected: MinOver,
    },
    /// Learnt with another state and action encoding.
    #[error("policy uses encoding `{found}`, expected `{expected}`")]
    Encoding {
        /// The policy's encoding id.
        found: String,
        /// The caller's.
        expected: String,
    },
    /// Learnt with another value-function layout.
    #[error("policy has layout {found}, expected {expected}")]
    Layout {
        /// The policy's layout, as JSON.
        found: String,
        /// The caller's, as JSON.
        expected: String,
    },
    /// A dimension differs.
    #[error("policy has {name} = {found}, expected {expected}")]
    Dimension {
        /// `n_states`, `n_actions` or `n_opponent_actions`.
        name: &'static str,
        /// The policy's.
        found: usize,
        /// The caller's.
        expected: usize,
    },
}

/// A [`PolicyError`] with the file it concerns.
#[derive(Debug, thiserror::Error)]
#[error("policy file `{}`: {error}", path.display())]
pub struct PolicyFileError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    #[source]
    pub error: PolicyError,
}

fn corrupt(reason: impl Into<String>) -> PolicyError {
    PolicyError::Corrupt {
        reason: reason.into(),
    }
}

fn layout_json(layout: &Layout) -> String {
    // A `Layout` holds only numbers, strings and enums: it always serialises.
    serde_json::to_string(layout).unwrap_or_else(|e| format!("<unserialisable layout: {e}>"))
}

/// FNV-1a over the bytes of every field but the checksum itself (`min_over` and `visits`
/// only when present in the file, so that a file written before they existed checks).
fn checksum(p: &Policy) -> String {
    const OFFSET: u64 = 0xCBF2_9CE4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01B3;
    let mut h = OFFSET;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ u64::from(b)).wrapping_mul(PRIME);
        }
    };
    eat(&u64::from(p.format_version).to_le_bytes());
    for text in [
        p.algorithm.policy_name(),
        &p.encoding,
        &layout_json(&p.layout),
    ] {
        eat(&(text.len() as u64).to_le_bytes());
        eat(text.as_bytes());
    }
    for n in [
        p.n_states,
        p.n_actions,
        p.n_opponent_actions,
        p.values.len(),
    ] {
        eat(&(n as u64).to_le_bytes());
    }
    for v in &p.values {
        eat(&v.to_bits().to_le_bytes());
    }
    if p.min_over != MinOver::All {
        let name = p.min_over.name();
        eat(&(name.len() as u64).to_le_bytes());
        eat(name.as_bytes());
    }
    if let Some(visits) = &p.visits {
        eat(&(visits.len() as u64).to_le_bytes());
        for c in visits {
            eat(&c.to_le_bytes());
        }
    }
    format!("fnv1a64:{h:016x}")
}

impl Policy {
    /// A policy of the current format version, without visit counts.
    pub fn new(spec: PolicySpec, values: Vec<f64>) -> Policy {
        Policy {
            format_version: FORMAT_VERSION,
            algorithm: spec.algorithm,
            min_over: spec.min_over,
            encoding: spec.encoding,
            layout: spec.layout,
            n_states: spec.n_states,
            n_actions: spec.n_actions,
            n_opponent_actions: spec.n_opponent_actions,
            values,
            visits: None,
        }
    }

    /// Everything but the values.
    pub fn spec(&self) -> PolicySpec {
        PolicySpec {
            algorithm: self.algorithm,
            min_over: self.min_over,
            encoding: self.encoding.clone(),
            layout: self.layout.clone(),
            n_states: self.n_states,
            n_actions: self.n_actions,
            n_opponent_actions: self.n_opponent_actions,
        }
    }

    /// Checks that the policy is whole and is what `expected` describes.
    pub fn check(&self, expected: &PolicySpec) -> Result<(), PolicyError> {
        if self.format_version != FORMAT_VERSION {
            return Err(PolicyError::FormatVersion {
                found: self.format_version.into(),
                expected: FORMAT_VERSION,
            });
        }
        let want = self
            .n_states
            .checked_mul(self.n_actions)
            .and_then(|n| n.checked_mul(self.n_opponent_actions));
        if want != Some(self.values.len()) {
            return Err(corrupt(format!(
                "{} values for {} x {} x {}",
                self.values.len(),
                self.n_states,
                self.n_actions,
                self.n_opponent_actions
            )));
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(corrupt(format!("value {i} is not finite")));
        }
        match &self.visits {
            Some(v) if v.len() != self.values.len() => {
                return Err(corrupt(format!(
                    "{} visit counts for {} values",
                    v.len(),
                    self.values.len()
                )))
            }
            None if self.min_over == MinOver::Observed => {
                return Err(corrupt(
                    "min over observed opponent actions without the visit counts",
                ))
            }
            _ => {}
        }
        if self.algorithm != expected.algorithm {
            return Err(PolicyError::Algorithm {
                found: self.algorithm,
                expected: expected.algorithm,
            });
        }
        if self.min_over != expected.min_over {
            return Err(PolicyError::MinOver {
                found: self.min_over,
                expected: expected.min_over,
            });
        }
        if self.encoding != expected.encoding {
            return Err(PolicyError::Encoding {
                found: self.encoding.clone(),
                expected: expected.encoding.clone(),
            });
        }
        if self.layout != expected.layout {
            return Err(PolicyError::Layout {
                found: layout_json(&self.layout),
                expected: layout_json(&expected.layout),
            });
        }
        for (name, found, expected) in [
            ("n_states", self.n_states, expected.n_states),
            ("n_actions", self.n_actions, expected.n_actions),
            (
                "n_opponent_actions",
                self.n_opponent_actions,
                expected.n_opponent_actions,
            ),
        ] {
            if found != expected {
                return Err(PolicyError::Dimension {
                    name,
                    found,
                    expected,
                });
            }
        }
        Ok(())
    }

    /// The file content: one line of JSON.
    pub fn to_json(&self) -> String {
        let stored = StoredPolicy {
            format_version: self.format_version,
            algorithm: self.algorithm,
            encoding: self.encoding.clone(),
            layout: self.layout.clone(),
            n_states: self.n_states,
            n_actions: self.n_actions,
            n_opponent_actions: self.n_opponent_actions,
            min_over: self.min_over,
            checksum: checksum(self),
            values: self.values.clone(),
            visits: self.visits.clone(),
        };
        // Plain data with string keys: serialisation cannot fail. Non-finite values, which
        // JSON cannot hold, are written as null and refused on loading.
        let mut text = serde_json::to_string(&stored).unwrap_or_default();
        text.push('\n');
        text
    }

    /// Parses file content and checks it against `expected`.
    pub fn from_json(text: &str, expected: &PolicySpec) -> Result<Policy, PolicyError> {
        let policy = Policy::parse(text)?;
        policy.check(expected)?;
        Ok(policy)
    }

    /// Parses file content that is whole (format version, checksum, values that fit the
    /// dimensions, all finite) without an expectation: for a caller that learns from the
    /// file what it holds (its algorithm) before checking it with [`Policy::check`].
    pub fn parse(text: &str) -> Result<Policy, PolicyError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| corrupt(format!("not valid JSON: {e}")))?;
        let version = value
            .get("format_version")
            .ok_or_else(|| corrupt("no format_version"))?
            .as_u64()
            .ok_or_else(|| corrupt("format_version is not an unsigned integer"))?;
        if version != u64::from(FORMAT_VERSION) {
            return Err(PolicyError::FormatVersion {
                found: version,
                expected: FORMAT_VERSION,
            });
        }
        let stored: StoredPolicy =
            serde_json::from_value(value).map_err(|e| corrupt(e.to_string()))?;
        let policy = Policy {
            format_version: stored.format_version,
            algorithm: stored.algorithm,
            min_over: stored.min_over,
            encoding: stored.encoding,
            layout: stored.layout,
            n_states: stored.n_states,
            n_actions: stored.n_actions,
            n_opponent_actions: stored.n_opponent_actions,
            values: stored.values,
            visits: stored.visits,
        };
        let computed = checksum(&policy);
        if computed != stored.checksum {
            return Err(corrupt(format!(
                "checksum mismatch: the file says {}, its content gives {computed}",
                stored.checksum
            )));
        }
        policy.check(&policy.spec())?;
        Ok(policy)
    }

    /// Writes the policy to `path`, through a temporary file beside it and a rename, so a
    /// reader never sees a half-written file.
    pub fn save(&self, path: &Path) -> Result<(), PolicyFileError> {
        let in_file = |error: std::io::Error| PolicyFileError {
            path: path.to_owned(),
            error: error.into(),
        };
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        std::fs::write(&tmp, self.to_json()).map_err(in_file)?;
        std::fs::rename(&tmp, path).map_err(in_file)
    }

    /// Reads the policy at `path`, whole but without an expectation (see [`Policy::parse`]).
    pub fn read(path: &Path) -> Result<Policy, PolicyFileError> {
        let in_file = |error: PolicyError| PolicyFileError {
            path: path.to_owned(),
            error,
        };
        let bytes = std::fs::read(path).map_err(|e| in_file(e.into()))?;
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| in_file(corrupt(format!("not UTF-8 text: {e}"))))?;
        Policy::parse(text).map_err(in_file)
    }

    /// Reads the policy at `path` and checks it against `expected`.
    pub fn load(path: &Path, expected: &PolicySpec) -> Result<Policy, PolicyFileError> {
        let in_file = |error: PolicyError| PolicyFileError {
            path: path.to_owned(),
            error,
        };
        let bytes = std::fs::read(path).map_err(|e| in_file(e.into()))?;
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| in_file(corrupt(format!("not UTF-8 text: {e}"))))?;
        Policy::from_json(text, expected).map_err(in_file)
    }
}
