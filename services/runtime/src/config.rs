//! The stack config (`config/stack.toml`), parsed strictly: an unknown key, a wrong type or
//! a bad value is a [`ConfigError`] whose one-line message names the file and the key path.
//! Parsing (`serde`, `deny_unknown_fields`) is followed by [`StackConfig::validate`] for
//! the rules that span keys (ids, ports and endpoints unique, rates positive).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod choice;
mod opponent;
mod stack;
pub use choice::{DefenderName, FormationName};
pub use opponent::{OpponentKind, UnknownOpponent};
pub use stack::{StackSection, MAX_RT_PRIORITY, MAX_TICK_SPIN_US};

/// Exit code of every process for a bad config or bad command line.
pub const EXIT_BAD_CONFIG: i32 = 2;

/// A config that cannot be used. `Display` is one line: `FILE: KEY: what is wrong`.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {reason}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The OS's reason.
        reason: String,
    },
    /// TOML syntax, an unknown key, a wrong type.
    #[error("{file}: {key}: {reason}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// Dotted key path (`control.max_command_age_ms`, `robots[2].port`).
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A value that parses but cannot be used.
    #[error("{file}: {key}: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted key path.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

/// How a service wakes up for its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trigger {
    /// Sleep on the input's iceoryx2 event, with a deadline.
    Event,
    /// Poll the input at a fixed period.
    Poll,
}

/// When srp-tx sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SrpMode {
    /// The paper's round robin: once per cycle, in the robot's own slot.
    Slotted,
    /// As soon as a new command arrives, and again in the slot.
    Immediate,
}

impl SrpMode {
    /// The config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            SrpMode::Slotted => "slotted",
            SrpMode::Immediate => "immediate",
        }
    }
}

/// `[match]`
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MatchSection {
    /// Robots per team: 5 plays 5-vs-5 on 2.20 × 1.80 m, 3 plays 3-vs-3 on 1.50 × 1.30 m.
    pub team_size: usize,
    /// The opposing team.
    pub opponent: OpponentKind,
    /// Length of a half.
    pub half_minutes: f64,
    /// The referee starts the match at the latest this long after field-sim starts.
    pub pre_game_timeout_s: f64,
    /// Seed of the world (camera noise, opponents).
    pub seed: u64,
}

/// `[physics]`
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSection {
    /// Physics step rate (at least 500).
    pub rate_hz: u32,
    /// CPU to pin the physics loop to (not field-sim's other threads).
    pub cpu: Option<usize>,
}

/// `[camera]`
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// Frame rate.
    pub rate_hz: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Per-pixel noise σ on a 0–255 scale.
    pub noise_sigma: f32,
    /// Brightness change across the field (0.25: ±25 %).
    pub lighting_gradient: f32,
    /// Radial lens distortion k1 (normalised coordinates; negative is barrel).
    pub distortion_k1: f32,
}

/// A service's wake-up policy (`[vision]`, `[strategy]`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceSection {
    /// Event-triggered or polling.
    pub trigger: Trigger,
    /// Period when polling.
    pub poll_period_ms: f64,
    /// When triggered: wake up at the latest after this long without input.
    pub deadline_ms: f64,
    /// CPU to pin the service's loop to (not its helper threads).
    pub cpu: Option<usize>,
}

/// `[strategy]`: the wake-up policy (as [`ServiceSection`]) and the formation policy.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StrategySection {
    /// Event-triggered or polling.
    pub trigger: Trigger,
    /// Period when polling.
    pub poll_period_ms: f64,
    /// When triggered: wake up at the latest after this long without input.
    pub deadline_ms: f64,
    /// CPU to pin the service's loop to (not its helper threads).
    pub cpu: Option<usize>,
    /// The learnt formation policy to play by, as `soccer train` saved it: the base name
    /// of `<policy>.helpers.json` and `<policy>.defender.json`, or their folder. Empty: the
    /// built-in choice (normal formation, middle defender). Relative paths are relative to
    /// the working directory; [`StackConfig::load`] makes them absolute.
    #[serde(default)]
    pub policy: PathBuf,
    /// Keep learning during the match (ε-greedy, the tables of `policy` updated in place).
    #[serde(default)]
    pub learn_online: bool,
    /// Where to write what was learnt when strategy stops (same naming as `policy`);
    /// empty: not saved. Needs `learn_online`.
    #[serde(default)]
    pub save_policy: PathBuf,
    /// Without `policy`: the helpers' formation to play.
    #[serde(default)]
    pub formation: FormationName,
    /// Without `policy`: the defender's position to play.
    #[serde(default)]
    pub defender_position: DefenderName,
}

/// `[control]`
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSection {
    /// Event-triggered (on team commands) or polling.
    pub trigger: Trigger,
    /// The supervision tick: silent inputs are noticed within one tick.
    pub tick_ms: f64,
    /// Period when polling.
    pub poll_period_ms: f64,
    /// Never forward a command computed from a frame older than this.
    pub max_command_age_ms: f64,
    /// Strategy is stale when its newest command is older than this: control takes over.
    pub stale_after_ms: f64,
    /// Fresh commands needed in a row before control hands back to strategy.
    pub handback_commands: u32,
    /// Before kickoff, wait at most this long for every link, then play with who is up.
    pub link_wait_timeout_ms: f64,
    /// Wheel speed limit.
    pub max_speed_mm_s: f32,
    /// Wheel acceleration limit.
    pub max_accel_mm_s2: f32,
    /// Processes that may hold an emergency-stop sender at once (`soccer estop`, each
    /// `soccer top`); one more is refused with an error naming this limit.
    #[serde(default = "default_estop_senders")]
    pub estop_senders: usize,
    /// CPU to pin the service's loop to (not its helper threads).
    pub cpu: Option<usize>,
}

fn default_estop_senders() -> usize {
    16
}

/// `[srp]`
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SrpSection {
    /// Slotted round robin, or immediate plus the slot.
    pub mode: SrpMode,
    /// Round-robin cycle: each robot's transmitter sends once per cycle, in its own slot.
    pub cycle_ms: f64,
    /// Radio link rate (8N1).
    pub baud: u32,
    /// The robot stops when no valid frame arrived for this long.
    pub watchdog_ms: u32,
    /// A write blocked this long is a stalled link.
    pub stall_timeout_ms: f64,
}

/// How srp-tx reaches a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkKind {
    /// A Unix stream socket (the simulated robot in field-sim).
    Unix,
    /// A serial tty (a Bluetooth SPP `/dev/rfcommN`).
    Serial,
}

/// `[[robots]]`: one of our robots.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// Robot id, 0..team_size.
    pub id: u8,
    /// SRP port number (the robot drops frames of other ports).
    pub port: u8,
    /// SRP service number.
    pub service: u16,
    /// Link kind.
    pub link: LinkKind,
    /// Unix: socket file name inside the stack's runtime folder (or an absolute path).
    /// Serial: the tty path.
    pub endpoint: PathBuf,
    /// CPU to pin this robot's transmitter loop to (not its helper threads).
    pub cpu: Option<usize>,
}

/// `[supervision]`: how `soccer run` restarts a service that died (an OTP-style restart
/// intensity: more than `max_restarts` restarts within `within_s` stops the whole stack).
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisionSection {
    /// Restarts allowed within `within_s`; one more stops the stack. 0: never restart.
    pub max_restarts: u32,
    /// The window of the restart intensity, s.
    pub within_s: f64,
    /// Wait before a service's first restart, ms; doubled for each further restart of the
    /// same service within the window.
    pub backoff_initial_ms: f64,
    /// The longest wait before a restart, ms.
    pub backoff_max_ms: f64,
    /// A service whose loops stopped making progress for this long is hung: it is killed
    /// (SIGKILL) and restarted like one that died. Must be above every loop period and
    /// deadline of the config.
    #[serde(default = "default_hang_timeout_ms")]
    pub hang_timeout_ms: f64,
    /// A service with no first progress report this long after its start is hung.
    #[serde(default = "default_startup_timeout_ms")]
    pub startup_timeout_ms: f64,
}

fn default_hang_timeout_ms() -> f64 {
    500.0
}

fn default_startup_timeout_ms() -> f64 {
    5000.0
}

impl Default for SupervisionSection {
    fn default() -> Self {
        SupervisionSection {
            max_restarts: 5,
            within_s: 30.0,
            backoff_initial_ms: 50.0,
            backoff_max_ms: 1000.0,
            hang_timeout_ms: default_hang_timeout_ms(),
            startup_timeout_ms: default_startup_timeout_ms(),
        }
    }
}

/// How long the camera thread of field-sim waits for a capture before it looks at its flags
/// (a loop deadline that is not a config key).
pub const CAMERA_WAIT_MS: f64 = 100.0;
/// How long a firmware thread of field-sim waits in `poll` at most.
pub const FIRMWARE_POLL_MS: f64 = 10.0;

/// The whole stack config.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StackConfig {
    /// `[stack]`
    pub stack: StackSection,
    /// `[match]`
    #[serde(rename = "match")]
    pub game: MatchSection,
    /// `[physics]`
    pub physics: PhysicsSection,
    /// `[camera]`
    pub camera: CameraSection,
    /// `[vision]`
    pub vision: ServiceSection,
    /// `[strategy]`
    pub strategy: StrategySection,
    /// `[control]`
    pub control: ControlSection,
    /// `[srp]`
    pub srp: SrpSection,
    /// `[supervision]` (optional: the defaults)
    #[serde(default)]
    pub supervision: SupervisionSection,
    /// `[[robots]]`
    pub robots: Vec<RobotSection>,
}

impl StackConfig {
    /// Reads, parses and validates `file`.
    pub fn load(file: &Path) -> Result<StackConfig, ConfigError> {
        let text = std::fs::read_to_string(file).map_err(|e| ConfigError::Read {
            file: file.to_path_buf(),
            reason: e.to_string(),
        })?;
        let mut config = Self::parse(file, &text)?;
        config.validate(file)?;
        config.absolute_paths();
        Ok(config)
    }

    /// Makes the relative file paths that every process must agree on absolute (relative to
    /// the working directory), so the effective config names the same files for each.
    fn absolute_paths(&mut self) {
        let s = &mut self.strategy;
        for p in [&mut s.policy, &mut s.save_policy] {
            if !p.as_os_str().is_empty() && p.is_relative() {
                if let Ok(cwd) = std::env::current_dir() {
                    *p = cwd.join(&*p);
                }
            }
        }
    }

    /// Parses `text` (named `file` in errors) without validating.
    pub fn parse(file: &Path, text: &str) -> Result<StackConfig, ConfigError> {
        let de = toml::Deserializer::new(text);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            let reason = one_line(inner.message());
            let key = if key == "." || key.is_empty() {
                match inner.span() {
                    Some(span) => format!("line {}", line_of(text, span.start)),
                    None => "(top level)".to_string(),
                }
            } else {
                key
            };
            ConfigError::Parse {
                file: file.to_path_buf(),
                key,
                reason,
            }
        })
    }

    /// The rules that span keys.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| ConfigError::Invalid {
            file: file.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        let p = &self.stack.prefix;
        if p.is_empty() || p.len() > 32 || !p.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
        {
            return Err(bad(
                "stack.prefix",
                format!("{p:?} must be 1..32 letters, digits or '-'"),
            ));
        }
        if self.stack.rt_priority > MAX_RT_PRIORITY {
            return Err(bad(
                "stack.rt_priority",
                format!(
                    "{} is above the cap {MAX_RT_PRIORITY} (0 = normal scheduling)",
                    self.stack.rt_priority
                ),
            ));
        }
        let n = self.game.team_size;
        if !(1..=shared_types::MAX_TEAM_SIZE).contains(&n) {
            return Err(bad(
                "match.team_size",
                format!("{n} is not in 1..={}", shared_types::MAX_TEAM_SIZE),
            ));
        }
        positive(file, "match.half_minutes", self.game.half_minutes)?;
        positive(
            file,
            "match.pre_game_timeout_s",
            self.game.pre_game_timeout_s,
        )?;
        if self.physics.rate_hz < 500 || self.physics.rate_hz > 10_000 {
            return Err(bad(
                "physics.rate_hz",
                format!("{} is not in 500..=10000", self.physics.rate_hz),
            ));
        }
        if self.camera.rate_hz == 0 || self.camera.rate_hz > 240 {
            return Err(bad(
                "camera.rate_hz",
                format!("{} is not in 1..=240", self.camera.rate_hz),
            ));
        }
        let px = self.camera.width as usize * self.camera.height as usize * 3;
        if self.camera.width < 160 || self.camera.height < 120 || px > shared_types::MAX_FRAME_BYTES
        {
            return Err(bad(
                "camera.width",
                format!(
                    "{}x{} must be between 160x120 and 1280x960",
                    self.camera.width, self.camera.height
                ),
            ));
        }
        if !(0.0..=50.0).contains(&self.camera.noise_sigma) {
            return Err(bad("camera.noise_sigma", "must be in 0..=50".into()));
        }
        if !(0.0..0.8).contains(&self.camera.lighting_gradient) {
            return Err(bad("camera.lighting_gradient", "must be in 0..0.8".into()));
        }
        if !(-0.3..=0.3).contains(&self.camera.distortion_k1) {
            return Err(bad("camera.distortion_k1", "must be in -0.3..=0.3".into()));
        }
        positive(file, "vision.poll_period_ms", self.vision.poll_period_ms)?;
        positive(file, "vision.deadline_ms", self.vision.deadline_ms)?;
        let st = &self.strategy;
        positive(file, "strategy.poll_period_ms", st.poll_period_ms)?;
        positive(file, "strategy.deadline_ms", st.deadline_ms)?;
        if st.learn_online && st.policy.as_os_str().is_empty() {
            return Err(bad(
                "strategy.learn_online",
                "needs strategy.policy, the policy to go on learning from".into(),
            ));
        }
        let built_in = (FormationName::default(), DefenderName::default());
        if !st.policy.as_os_str().is_empty() && (st.formation, st.defender_position) != built_in {
            return Err(bad(
                "strategy.formation",
                "and strategy.defender_position choose when there is no policy; with strategy.policy the policy chooses".into(),
            ));
        }
        if !st.save_policy.as_os_str().is_empty() && !st.learn_online {
            return Err(bad(
                "strategy.save_policy",
                "needs strategy.learn_online = true (nothing is learnt otherwise)".into(),
            ));
        }
        let c = &self.control;
        positive(file, "control.tick_ms", c.tick_ms)?;
        positive(file, "control.poll_period_ms", c.poll_period_ms)?;
        positive(file, "control.max_command_age_ms", c.max_command_age_ms)?;
        let sv = &self.supervision;
        positive(file, "supervision.within_s", sv.within_s)?;
        positive(
            file,
            "supervision.backoff_initial_ms",
            sv.backoff_initial_ms,
        )?;
        positive(file, "supervision.backoff_max_ms", sv.backoff_max_ms)?;
        positive(
            file,
            "supervision.startup_timeout_ms",
            sv.startup_timeout_ms,
        )?;
        positive(file, "supervision.hang_timeout_ms", sv.hang_timeout_ms)?;
        if let Some((key, ms)) = self
            .loop_waits_ms()
            .into_iter()
            .find(|&(_, ms)| sv.hang_timeout_ms <= ms)
        {
            return Err(bad(
                "supervision.hang_timeout_ms",
                format!(
                    "{} is not above {key} ({ms} ms): a loop that waits that long would be killed as hung",
                    sv.hang_timeout_ms
                ),
            ));
        }
        if !(1..=64).contains(&c.estop_senders) {
            return Err(bad(
                "control.estop_senders",
                format!("{} is not in 1..=64", c.estop_senders),
            ));
        }
        if sv.backoff_max_ms < sv.backoff_initial_ms {
            return Err(bad(
                "supervision.backoff_max_ms",
                format!(
                    "{} is below backoff_initial_ms ({})",
                    sv.backoff_max_ms, sv.backoff_initial_ms
                ),
            ));
        }
        positive(file, "control.stale_after_ms", c.stale_after_ms)?;
        positive(file, "control.link_wait_timeout_ms", c.link_wait_timeout_ms)?;
        positive(file, "control.max_speed_mm_s", c.max_speed_mm_s as f64)?;
        positive(file, "control.max_accel_mm_s2", c.max_accel_mm_s2 as f64)?;
        if c.max_speed_mm_s > shared_types::MAX_WHEEL_SPEED_MM_S {
            return Err(bad(
                "control.max_speed_mm_s",
                format!(
                    "exceeds the robots' {} mm/s",
                    shared_types::MAX_WHEEL_SPEED_MM_S
                ),
            ));
        }
        positive(file, "srp.cycle_ms", self.srp.cycle_ms)?;
        positive(file, "srp.stall_timeout_ms", self.srp.stall_timeout_ms)?;
        if self.srp.baud < 1200 {
            return Err(bad("srp.baud", format!("{} is below 1200", self.srp.baud)));
        }
        if self.srp.watchdog_ms == 0 {
            return Err(bad("srp.watchdog_ms", "must be positive".into()));
        }
        let airtime_ms = srp_airtime_ms(self.srp.baud);
        let slot_ms = self.srp.cycle_ms / n as f64;
        if slot_ms < airtime_ms {
            return Err(bad(
                "srp.cycle_ms",
                format!(
                    "{} ms gives {n} slots of {slot_ms:.2} ms, shorter than one frame's airtime of {airtime_ms:.2} ms at {} baud",
                    self.srp.cycle_ms, self.srp.baud
                ),
            ));
        }
        if (self.srp.watchdog_ms as f64) < 2.0 * self.srp.cycle_ms {
            return Err(bad(
                "srp.watchdog_ms",
                "must be at least two SRP cycles, or a robot stops between its own frames".into(),
            ));
        }
        if self.robots.len() != n {
            return Err(bad(
                "robots",
                format!(
                    "{} robots listed but match.team_size is {n}",
                    self.robots.len()
                ),
            ));
        }
        let (mut ids, mut ports, mut services, mut endpoints) = (
            HashSet::new(),
            HashSet::new(),
            HashSet::new(),
            HashSet::new(),
        );
        for (i, r) in self.robots.iter().enumerate() {
            if r.id as usize >= n {
                return Err(bad(
                    &format!("robots[{i}].id"),
                    format!("{} is not in 0..{n}", r.id),
                ));
            }
            if !ids.insert(r.id) {
                return Err(bad(
                    &format!("robots[{i}].id"),
                    format!("duplicate id {}", r.id),
                ));
            }
            if !ports.insert(r.port) {
                return Err(bad(
                    &format!("robots[{i}].port"),
                    format!("duplicate port {}", r.port),
                ));
            }
            if !services.insert(r.service) {
                return Err(bad(
                    &format!("robots[{i}].service"),
                    format!("duplicate service {}", r.service),
                ));
            }
            if r.endpoint.as_os_str().is_empty() {
                return Err(bad(&format!("robots[{i}].endpoint"), "is empty".into()));
            }
            if !endpoints.insert(r.endpoint.clone()) {
                return Err(bad(
                    &format!("robots[{i}].endpoint"),
                    format!("duplicate endpoint {}", r.endpoint.display()),
                ));
            }
        }
        let spin = self.stack.tick_spin_us;
        let shortest_us = crate::rt::RtLoop::ALL
            .iter()
            .map(|l| l.period_ns(self) / 1_000)
            .min()
            .unwrap_or(0);
        if spin > MAX_TICK_SPIN_US || spin as u64 * 4 > shortest_us {
            return Err(bad(
                "stack.tick_spin_us",
                format!(
                    "{spin} is above {MAX_TICK_SPIN_US} or a quarter of the shortest real-time period ({shortest_us} us)"
                ),
            ));
        }
        Ok(())
    }

    /// Every time a steady-state loop of the stack may wait between two wake-ups (a period,
    /// a deadline, a blocking write), with the key that sets it; the hang timeout must exceed
    /// each.
    pub fn loop_waits_ms(&self) -> Vec<(&'static str, f64)> {
        vec![
            (
                "physics.rate_hz (one step)",
                1000.0 / self.physics.rate_hz as f64,
            ),
            (
                "camera.rate_hz (one frame)",
                1000.0 / self.camera.rate_hz as f64,
            ),
            ("the camera thread's wait", CAMERA_WAIT_MS),
            ("a firmware thread's poll", FIRMWARE_POLL_MS),
            (
                "the progress report period",
                shared_types::PROGRESS_PERIOD_NS as f64 * 1e-6,
            ),
            ("vision.poll_period_ms", self.vision.poll_period_ms),
            ("vision.deadline_ms", self.vision.deadline_ms),
            ("strategy.poll_period_ms", self.strategy.poll_period_ms),
            ("strategy.deadline_ms", self.strategy.deadline_ms),
            ("control.tick_ms", self.control.tick_ms),
            ("control.poll_period_ms", self.control.poll_period_ms),
            ("srp.cycle_ms", self.srp.cycle_ms),
            ("srp.stall_timeout_ms", self.srp.stall_timeout_ms),
        ]
    }

    /// The stack's runtime folder: the robots' sockets.
    pub fn stack_dir(&self) -> PathBuf {
        self.stack.run_dir.join(&self.stack.prefix)
    }

    /// The robot with `id`.
    pub fn robot(&self, id: u8) -> Option<&RobotSection> {
        self.robots.iter().find(|r| r.id == id)
    }

    /// Where robot `id`'s link endpoint is (Unix sockets relative to the runtime folder).
    pub fn endpoint_path(&self, r: &RobotSection) -> PathBuf {
        if r.endpoint.is_absolute() {
            r.endpoint.clone()
        } else {
            self.stack_dir().join(&r.endpoint)
        }
    }

    /// The field for this team size.
    pub fn geometry(&self) -> shared_types::FieldGeometry {
        shared_types::FieldGeometry::for_team_size(self.game.team_size)
    }
}

/// Airtime of one SRP frame (32 bytes, 8N1) at `baud`.
pub fn srp_airtime_ms(baud: u32) -> f64 {
    32.0 * 10.0 * 1000.0 / baud as f64
}

fn positive(file: &Path, key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            file: file.to_path_buf(),
            key: key.to_string(),
            reason: format!("{v} must be a positive number"),
        })
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_text() -> String {
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/stack.toml"
        ))
        .expect("config/stack.toml")
    }

    fn err(text: &str) -> String {
        let f = Path::new("x/stack.toml");
        match StackConfig::parse(f, text).and_then(|c| c.validate(f).map(|_| c)) {
            Ok(_) => panic!("accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn the_default_config_is_valid() {
        let c = StackConfig::parse(Path::new("stack.toml"), &default_text()).unwrap();
        c.validate(Path::new("stack.toml")).unwrap();
        assert_eq!(c.game.team_size, 5);
    }

    #[test]
    fn a_misspelt_key_names_file_and_key_on_one_line() {
        let t = default_text().replace("max_command_age_ms", "max_comand_age_ms");
        let e = err(&t);
        assert!(e.starts_with("x/stack.toml: control"), "{e}");
        assert!(e.contains("max_comand_age_ms"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn a_wrong_type_names_the_key() {
        let t = default_text().replace("rate_hz = 500", "rate_hz = \"fast\"");
        let e = err(&t);
        assert!(e.contains("physics.rate_hz"), "{e}");
    }

    #[test]
    fn duplicate_ports_are_refused() {
        let t = default_text().replace("port = 11", "port = 10");
        let e = err(&t);
        assert!(
            e.contains("robots[1].port") && e.contains("duplicate"),
            "{e}"
        );
    }

    #[test]
    fn duplicate_ids_are_refused() {
        let t = default_text().replace("id = 1\n", "id = 0\n");
        let e = err(&t);
        assert!(e.contains("robots[1].id"), "{e}");
    }

    #[test]
    fn a_prefix_with_an_underscore_is_refused() {
        // `iox2_a_` would also match the files of a stack named `a_b`.
        let t = default_text().replace("prefix = \"soccer\"", "prefix = \"soc_cer\"");
        assert!(err(&t).contains("stack.prefix"));
    }

    #[test]
    fn a_spin_longer_than_a_quarter_period_is_refused() {
        let spin = |us: u32, rate: u32| {
            default_text()
                .replace("# tick_spin_us = 50 ", &format!("tick_spin_us = {us}"))
                .replace("rate_hz = 500 ", &format!("rate_hz = {rate}"))
        };
        let ok = |t: &str| {
            let f = Path::new("x/stack.toml");
            StackConfig::parse(f, t).and_then(|c| c.validate(f)).is_ok()
        };
        assert!(ok(&spin(200, 1000)));
        // Above the cap; above a quarter of a 0.5 ms physics step.
        for (us, rate) in [(201, 1000), (126, 2000)] {
            let e = err(&spin(us, rate));
            assert!(
                e.contains("stack.tick_spin_us") && e.contains(&us.to_string()),
                "{e}"
            );
        }
        assert!(ok(&spin(125, 2000)));
    }

    #[test]
    fn a_missing_file_is_named() {
        let e = StackConfig::load(Path::new("/nonexistent/stack.toml")).unwrap_err();
        assert!(e
            .to_string()
            .starts_with("/nonexistent/stack.toml: cannot read"));
    }

    #[test]
    fn the_policy_keys_default_to_the_built_in_choice() {
        let c = StackConfig::parse(Path::new("stack.toml"), &default_text()).unwrap();
        assert!(c.strategy.policy.as_os_str().is_empty());
        assert!(!c.strategy.learn_online);
        assert!(c.strategy.save_policy.as_os_str().is_empty());
        // The keys are optional: a config without them is the same.
        let t = default_text()
            .lines()
            .filter(|l| {
                ![
                    "policy",
                    "learn_online",
                    "save_policy",
                    "formation",
                    "defender_position",
                ]
                .iter()
                .any(|k| l.starts_with(k))
            })
            .collect::<Vec<_>>()
            .join("\n");
        let c = StackConfig::parse(Path::new("stack.toml"), &t).unwrap();
        c.validate(Path::new("stack.toml")).unwrap();
    }

    #[test]
    fn online_learning_needs_a_policy_and_saving_needs_online_learning() {
        let t = default_text().replace("learn_online = false", "learn_online = true");
        assert!(err(&t).contains("strategy.learn_online"), "{}", err(&t));
        let t = default_text().replace("save_policy = \"\"", "save_policy = \"out/p\"");
        assert!(err(&t).contains("strategy.save_policy"), "{}", err(&t));
        // The built-in choice is the policy's to make when there is one; a bad name is named.
        let t = default_text()
            .replace("policy = \"\"", "policy = \"p\"")
            .replace("formation = \"normal\"", "formation = \"attack\"");
        assert!(err(&t).contains("strategy.formation"), "{}", err(&t));
        let t = default_text().replace("formation = \"normal\"", "formation = \"wedge\"");
        assert!(err(&t).contains("wedge"), "{}", err(&t));
        let t = default_text().replace("learn_online = false", "lern_online = false");
        let e = err(&t);
        assert!(
            e.starts_with("x/stack.toml: strategy") && e.contains("lern_online"),
            "{e}"
        );
    }

    #[test]
    fn relative_policy_paths_become_absolute() {
        let dir = std::env::temp_dir().join(format!("cfg-abs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("stack.toml");
        let t = default_text().replace("\npolicy = \"\"", "\npolicy = \"trained/policy\"");
        std::fs::write(&file, t).unwrap();
        let c = StackConfig::load(&file).unwrap();
        assert!(c.strategy.policy.is_absolute());
        assert!(c.strategy.policy.ends_with("trained/policy"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_hang_timeout_must_exceed_every_loop_wait_and_names_the_one() {
        let t = default_text().replace("hang_timeout_ms = 500.0", "hang_timeout_ms = 100.0");
        let e = err(&t);
        assert!(
            e.contains("supervision.hang_timeout_ms") && e.contains("the camera thread's wait"),
            "{e}"
        );
        let t = default_text()
            .replace("hang_timeout_ms = 500.0", "hang_timeout_ms = 400.0")
            .replace("deadline_ms = 100.0", "deadline_ms = 450.0");
        let e = err(&t);
        assert!(e.contains("vision.deadline_ms (450 ms)"), "{e}");
        let t = default_text().replace("hang_timeout_ms = 500.0", "hang_timeout_ms = 460.0");
        let c = StackConfig::parse(Path::new("x"), &t).unwrap();
        c.validate(Path::new("x")).unwrap();
        assert_eq!(c.supervision.hang_timeout_ms, 460.0);
    }

    #[test]
    fn the_estop_sender_limit_is_checked() {
        let c = StackConfig::parse(Path::new("x"), &default_text()).unwrap();
        assert_eq!(c.control.estop_senders, 16);
        let t = default_text().replace("estop_senders = 16", "estop_senders = 0");
        assert!(err(&t).contains("control.estop_senders"), "{}", err(&t));
    }

    #[test]
    fn a_bad_enum_value_names_the_key() {
        let t = default_text().replace("opponent = \"still\"", "opponent = \"lingo\"");
        let e = err(&t);
        assert!(e.contains("match.opponent"), "{e}");
    }
}
