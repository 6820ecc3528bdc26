//! Fault scenarios: TOML files under `config/faults/`, each a timeline of faults, parsed
//! strictly (an unknown key, a wrong type or a target that does not fit the kind is a
//! one-line error naming the file and the key).
//!
//! ```toml
//! name = "kill-vision"          # optional: the file's stem
//! about = "kill -9 of vision"   # optional
//! recover_max_ms = 2000         # optional: a slower recovery fails the scenario
//! timeout_s = 10.0              # optional: not recovered by then = not recovered
//!
//! [[fault]]
//! at_s = 0.0                    # earliest start, s after the scenario starts (and never
//!                               # before the previous fault of the timeline recovered)
//! kind = "kill"
//! target = "vision"
//! duration_s = 0.0              # stall, link-*, camera-drop: how long
//! param = 0                     # link-flap: half period ms; link-corrupt, camera-drop:
//!                               # per mille; link-latency: ms
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;
use shared_types::{FaultKind, FaultTarget};

/// What a fault does: a fault of the world, which field-sim applies when asked through its
/// fault service (its rules, spelling and parameter live with [`FaultKind`]), or one the
/// runner does itself to the stack's processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A fault of the world (a robot's link or firmware, the camera), applied by field-sim.
    World(FaultKind),
    /// `kill -9` of a service (the supervisor restarts it).
    Kill,
    /// SIGSTOP of a service for `duration_s`, then SIGCONT.
    Stall,
    /// `kill -9` of every service, then the whole stack started again.
    StackRestart,
    /// `soccer estop`: every robot stopped and the stop latched for the prefix.
    Estop,
    /// `soccer estop --release`: the latch released, play resumes.
    EstopRelease,
    /// A second transmitter tries to connect to a robot's link while the first is alive,
    /// for `duration_s`, and to send it commands.
    SecondTransmitter,
}

/// What a kind's target names.
enum Hits {
    /// A service process.
    Service,
    /// One of the config's robots.
    Robot,
    /// The camera.
    Camera,
    /// The whole stack (every robot and the camera for a world kind).
    Stack,
}

impl Kind {
    /// The runner's own kinds (world kinds are listed by [`FaultKind::ALL`]).
    const RUNNER: [Kind; 6] = [
        Kind::Kill,
        Kind::Stall,
        Kind::StackRestart,
        Kind::Estop,
        Kind::EstopRelease,
        Kind::SecondTransmitter,
    ];

    /// The spelling in scenario files and reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            Kind::World(k) => k.name(),
            Kind::Kill => "kill",
            Kind::Stall => "stall",
            Kind::StackRestart => "stack-restart",
            Kind::Estop => "estop",
            Kind::EstopRelease => "estop-release",
            Kind::SecondTransmitter => "second-transmitter",
        }
    }

    /// The kind spelled `name`. `clear` is field-sim's request to end faults, not a fault.
    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::RUNNER
            .into_iter()
            .find(|k| k.as_str() == name)
            .or_else(|| FaultKind::from_name(name).map(Kind::World))
            .filter(|k| *k != Kind::World(FaultKind::Clear))
    }

    /// Every spelling, for error messages.
    fn names() -> Vec<&'static str> {
        let world = FaultKind::ALL.into_iter().map(Kind::World);
        let all = world
            .chain(Kind::RUNNER)
            .filter(|k| *k != Kind::World(FaultKind::Clear));
        all.map(|k| k.as_str()).collect()
    }

    fn lasts(&self) -> bool {
        match self {
            Kind::World(k) => k.lasts(),
            Kind::Stall | Kind::SecondTransmitter => true,
            Kind::Kill | Kind::StackRestart | Kind::Estop | Kind::EstopRelease => false,
        }
    }

    /// The values `param` may take (`None`: the kind has none).
    fn param_range(&self) -> Option<std::ops::RangeInclusive<u32>> {
        match self {
            Kind::World(k) => k.param_range(),
            Kind::Kill
            | Kind::Stall
            | Kind::StackRestart
            | Kind::Estop
            | Kind::EstopRelease
            | Kind::SecondTransmitter => None,
        }
    }

    /// What its target names.
    fn hits(&self) -> Hits {
        match self {
            Kind::World(k) => match k.target() {
                FaultTarget::Robot => Hits::Robot,
                FaultTarget::Camera => Hits::Camera,
                FaultTarget::RobotOrAll => Hits::Stack,
            },
            Kind::Kill | Kind::Stall => Hits::Service,
            Kind::SecondTransmitter => Hits::Robot,
            Kind::StackRestart | Kind::Estop | Kind::EstopRelease => Hits::Stack,
        }
    }
}

impl<'de> Deserialize<'de> for Kind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Kind, D::Error> {
        let name = String::deserialize(d)?;
        Kind::from_name(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown kind {name:?}, expected one of {}",
                Kind::names().join(", ")
            ))
        })
    }
}

/// What a fault hits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A service process by name (`vision`, `srp-tx-2`).
    Service(String),
    /// Robot `id`'s link or firmware.
    Robot(u8),
    /// The camera.
    Camera,
    /// The whole stack.
    Stack,
}

impl Target {
    /// The spelling in scenario files and reports.
    pub fn label(&self) -> String {
        match self {
            Target::Service(s) => s.clone(),
            Target::Robot(id) => format!("robot-{id}"),
            Target::Camera => "camera".into(),
            Target::Stack => "stack".into(),
        }
    }
}

/// One fault of a timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Earliest start after the scenario's start, s.
    pub at_s: f64,
    /// What.
    pub kind: Kind,
    /// Whom.
    pub target: Target,
    /// How long, s (0 for instantaneous faults).
    pub duration_s: f64,
    /// The kind's parameter.
    pub param: u32,
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name (the file's stem unless given).
    pub name: String,
    /// One line about it.
    pub about: String,
    /// A recovery slower than this fails it.
    pub recover_max_ms: Option<f64>,
    /// A fault not recovered within this after its end counts as not recovered.
    pub timeout_s: f64,
    /// The timeline.
    pub faults: Vec<Fault>,
    /// Where it came from.
    pub file: PathBuf,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    #[serde(default)]
    about: String,
    recover_max_ms: Option<f64>,
    timeout_s: Option<f64>,
    fault: Vec<RawFault>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFault {
    #[serde(default)]
    at_s: f64,
    kind: Kind,
    target: String,
    #[serde(default)]
    duration_s: f64,
    #[serde(default)]
    param: u32,
}

/// A scenario file that cannot be used; `Display` is one line naming file and key.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// Dotted key path (`fault[1].target`).
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

/// Services a `kill` or `stall` may name, given the robot ids.
fn service_names(robot_ids: &[u8]) -> Vec<String> {
    let mut v: Vec<String> = ["field-sim", "vision", "strategy", "control"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    v.extend(robot_ids.iter().map(|id| format!("srp-tx-{id}")));
    v
}

impl Scenario {
    /// Parses `text` (named `file` in errors); `robot_ids` are the config's robots.
    pub fn parse(file: &Path, text: &str, robot_ids: &[u8]) -> Result<Scenario, ScenarioError> {
        let err = |key: String, reason: String| ScenarioError {
            file: file.to_path_buf(),
            key,
            reason,
        };
        let raw: RawScenario = serde_path_to_error::deserialize(toml::Deserializer::new(text))
            .map_err(|e| {
                let key = e.path().to_string();
                let reason = e.into_inner().message().replace('\n', " ");
                err(
                    if key == "." {
                        "(top level)".into()
                    } else {
                        key
                    },
                    reason,
                )
            })?;
        let name = raw.name.unwrap_or_else(|| {
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        });
        if name.is_empty() || name.contains(',') || name == "all" {
            return Err(err("name".into(), format!("{name:?} is not a usable name")));
        }
        if raw.fault.is_empty() {
            return Err(err(
                "fault".into(),
                "a scenario needs at least one fault".into(),
            ));
        }
        let timeout_s = raw.timeout_s.unwrap_or(10.0);
        if !(timeout_s.is_finite() && timeout_s > 0.0) {
            return Err(err(
                "timeout_s".into(),
                format!("{timeout_s} must be positive"),
            ));
        }
        if let Some(m) = raw.recover_max_ms {
            if !(m.is_finite() && m > 0.0) {
                return Err(err(
                    "recover_max_ms".into(),
                    format!("{m} must be positive"),
                ));
            }
        }
        let services = service_names(robot_ids);
        let mut faults = Vec::with_capacity(raw.fault.len());
        for (i, f) in raw.fault.into_iter().enumerate() {
            let key = |k: &str| format!("fault[{i}].{k}");
            if !(f.at_s.is_finite() && f.at_s >= 0.0) {
                return Err(err(key("at_s"), format!("{} must be 0 or more", f.at_s)));
            }
            if !(f.duration_s.is_finite() && f.duration_s >= 0.0 && f.duration_s <= 60.0) {
                return Err(err(
                    key("duration_s"),
                    format!("{} is not in 0..=60", f.duration_s),
                ));
            }
            if f.kind.lasts() && f.duration_s == 0.0 {
                return Err(err(
                    key("duration_s"),
                    format!("a {} fault needs a duration", f.kind.as_str()),
                ));
            }
            if !f.kind.lasts() && f.duration_s != 0.0 {
                return Err(err(
                    key("duration_s"),
                    format!(
                        "a {} fault happens at once: it takes no duration",
                        f.kind.as_str()
                    ),
                ));
            }
            match f.kind.param_range() {
                None if f.param != 0 => {
                    return Err(err(
                        key("param"),
                        format!("a {} fault takes no parameter", f.kind.as_str()),
                    ))
                }
                None => {}
                Some(range) if !range.contains(&f.param) => {
                    return Err(err(
                        key("param"),
                        format!(
                            "a {} fault needs a parameter in {}..={} ({} given)",
                            f.kind.as_str(),
                            range.start(),
                            range.end(),
                            f.param
                        ),
                    ))
                }
                Some(_) => {}
            }
            let robot = |target: &str| match target
                .strip_prefix("robot-")
                .and_then(|n| n.parse::<u8>().ok())
            {
                Some(id) if robot_ids.contains(&id) => Ok(Target::Robot(id)),
                _ => Err(err(
                    key("target"),
                    format!("{target:?} is not one of the config's robots (robot-<id>)"),
                )),
            };
            let named = |want: &str, target: Target| {
                if f.target == want {
                    Ok(target)
                } else {
                    Err(err(
                        key("target"),
                        format!("a {} targets {want:?}", f.kind.as_str()),
                    ))
                }
            };
            let target = match f.kind.hits() {
                Hits::Service => {
                    if !services.contains(&f.target) {
                        return Err(err(
                            key("target"),
                            format!(
                                "{:?} is not a service; expected one of {}",
                                f.target,
                                services.join(", ")
                            ),
                        ));
                    }
                    Target::Service(f.target.clone())
                }
                Hits::Robot => robot(&f.target)?,
                Hits::Camera => named("camera", Target::Camera)?,
                Hits::Stack => named("stack", Target::Stack)?,
            };
            faults.push(Fault {
                at_s: f.at_s,
                kind: f.kind,
                target,
                duration_s: f.duration_s,
                param: f.param,
            });
        }
        Ok(Scenario {
            name,
            about: raw.about,
            recover_max_ms: raw.recover_max_ms,
            timeout_s,
            faults,
            file: file.to_path_buf(),
        })
    }

    /// Reads and parses `file`.
    pub fn load(file: &Path, robot_ids: &[u8]) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(file).map_err(|e| ScenarioError {
            file: file.to_path_buf(),
            key: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        Scenario::parse(file, &text, robot_ids)
    }
}

/// Every `*.toml` scenario in `dir`, sorted by file name; names must be unique.
pub fn load_dir(dir: &Path, robot_ids: &[u8]) -> Result<Vec<Scenario>, ScenarioError> {
    let entries = std::fs::read_dir(dir).map_err(|e| ScenarioError {
        file: dir.to_path_buf(),
        key: "(folder)".into(),
        reason: format!("cannot list: {e}"),
    })?;
    let mut files: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut out: Vec<Scenario> = Vec::with_capacity(files.len());
    for f in files {
        let s = Scenario::load(&f, robot_ids)?;
        if let Some(other) = out.iter().find(|o| o.name == s.name) {
            return Err(ScenarioError {
                file: f,
                key: "name".into(),
                reason: format!("{:?} is also the name of {}", s.name, other.file.display()),
            });
        }
        out.push(s);
    }
    Ok(out)
}

/// The scenarios `selection` names (`all`, or names separated by commas).
pub fn select(all: Vec<Scenario>, selection: &str) -> Result<Vec<Scenario>, String> {
    if selection == "all" {
        return Ok(all);
    }
    let mut chosen = Vec::new();
    for name in selection
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
    {
        match all.iter().find(|s| s.name == name) {
            Some(s) => chosen.push(s.clone()),
            None => {
                let names: Vec<&str> = all.iter().map(|s| s.name.as_str()).collect();
                return Err(format!(
                    "--scenario {name:?}: no such scenario; there are: all, {}",
                    names.join(", ")
                ));
            }
        }
    }
    if chosen.is_empty() {
        return Err("--scenario: no scenario named".into());
    }
    Ok(chosen)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROBOTS: [u8; 5] = [0, 1, 2, 3, 4];

    fn parse(text: &str) -> Result<Scenario, String> {
        Scenario::parse(Path::new("f/kill.toml"), text, &ROBOTS).map_err(|e| e.to_string())
    }

    #[test]
    fn a_timeline_parses_with_defaults() {
        let s = parse(
            "[[fault]]\nkind = \"kill\"\ntarget = \"vision\"\n\n[[fault]]\nat_s = 5\nkind = \"link-flap\"\ntarget = \"robot-2\"\nduration_s = 3\nparam = 250\n",
        )
        .unwrap();
        assert_eq!(s.name, "kill");
        assert_eq!(s.timeout_s, 10.0);
        assert_eq!(s.faults.len(), 2);
        assert_eq!(s.faults[0].target, Target::Service("vision".into()));
        assert_eq!(s.faults[1].target, Target::Robot(2));
        assert_eq!(s.faults[1].param, 250);
    }

    #[test]
    fn errors_name_the_file_and_the_key_on_one_line() {
        let cases = [
            ("[[fault]]\nkind = \"kill\"\ntarget = \"vision\"\ncolour = 1\n", "fault[0]"),
            ("[[fault]]\nkind = \"explode\"\ntarget = \"vision\"\n", "fault[0].kind"),
            ("[[fault]]\nkind = \"kill\"\ntarget = \"visoin\"\n", "fault[0].target"),
            ("[[fault]]\nkind = \"link-drop\"\ntarget = \"robot-7\"\nduration_s = 1\n", "fault[0].target"),
            ("[[fault]]\nkind = \"link-drop\"\ntarget = \"robot-1\"\n", "fault[0].duration_s"),
            ("[[fault]]\nkind = \"link-corrupt\"\ntarget = \"robot-1\"\nduration_s = 1\n", "fault[0].param"),
            ("[[fault]]\nkind = \"camera-drop\"\ntarget = \"camera\"\nduration_s = 1\nparam = 2000\n", "fault[0].param"),
            ("[[fault]]\nkind = \"kill\"\ntarget = \"vision\"\nat_s = \"soon\"\n", "fault[0].at_s"),
            ("timeout_s = -1\n[[fault]]\nkind = \"kill\"\ntarget = \"vision\"\n", "timeout_s"),
            ("fault = []\n", "fault"),
        ];
        for (text, key) in cases {
            let e = parse(text).unwrap_err();
            assert!(e.starts_with("f/kill.toml: "), "{e}");
            assert!(e.contains(key), "{key}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }

    #[test]
    fn every_kind_is_spelled_once_and_clear_is_not_a_fault() {
        let names = Kind::names();
        for n in &names {
            assert_eq!(Kind::from_name(n).map(|k| k.as_str()), Some(*n));
        }
        let mut unique = names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), FaultKind::ALL.len() - 1 + Kind::RUNNER.len());
        assert_eq!(Kind::from_name("clear"), None);
        let e = parse("[[fault]]\nkind = \"clear\"\ntarget = \"stack\"\n").unwrap_err();
        assert!(
            e.contains("fault[0].kind") && e.contains("link-drop"),
            "{e}"
        );
    }

    #[test]
    fn selection_by_name_and_all() {
        let a = parse("name = \"a\"\n[[fault]]\nkind = \"kill\"\ntarget = \"vision\"\n").unwrap();
        let b = parse("name = \"b\"\n[[fault]]\nkind = \"estop\"\ntarget = \"stack\"\n").unwrap();
        let all = vec![a, b];
        assert_eq!(select(all.clone(), "all").unwrap().len(), 2);
        assert_eq!(select(all.clone(), "b").unwrap()[0].name, "b");
        assert_eq!(select(all.clone(), "b,a").unwrap()[1].name, "a");
        let e = select(all, "c").unwrap_err();
        assert!(e.contains("\"c\"") && e.contains("a, b"), "{e}");
    }

    #[test]
    fn the_shipped_scenarios_parse() {
        let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/faults"));
        let all = load_dir(dir, &ROBOTS).unwrap();
        assert!(all.len() >= 14, "{}", all.len());
    }
}
