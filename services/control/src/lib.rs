//! `control` is the gate between strategy and the robots (the paper's control subsystem,
//! §5.3): before kickoff it waits for the links; during play it forwards strategy's
//! commands within speed and acceleration limits, obeys the referee, and takes over with
//! the safe behaviour (stop) when strategy goes stale, handing back with hysteresis.
//!
//! It never forwards a command computed from a camera frame older than `max_command_age`.
//! It must never read ground truth, and never decide roles or paths: that is strategy's.

pub mod service;

use shared_types::{
    ControlMode, ControlStatus, GamePhase, GameState, HopStamp, LinkState, LinkStatus,
    RobotCommand, Role, TeamCommand, MAX_TEAM_SIZE,
};

/// A link status older than this means its transmitter is gone: the link counts as down.
pub const LINK_STATUS_TIMEOUT_NS: u64 = 500_000_000;

/// Control's parameters, from `[control]`.
#[derive(Debug, Clone, Copy)]
pub struct ControlConfig {
    /// Robots in the team.
    pub team_size: usize,
    /// Never forward a command from an older frame.
    pub max_command_age_ns: u64,
    /// Strategy is stale when its newest command's frame is older than this.
    pub stale_after_ns: u64,
    /// Fresh commands in a row before handing back to strategy.
    pub handback_commands: u32,
    /// Before kickoff: wait this long for every link.
    pub link_wait_timeout_ns: u64,
    /// Wheel speed limit.
    pub max_speed_mm_s: f32,
    /// Wheel acceleration limit.
    pub max_accel_mm_s2: f32,
}

/// What control saw since its last step.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inputs {
    /// A new team command, if one arrived.
    pub team: Option<TeamCommand>,
    /// The newest game state, if any was ever received.
    pub game: Option<GameState>,
    /// The newest link status per robot id, if any was ever received.
    pub links: [Option<LinkStatus>; MAX_TEAM_SIZE],
}

/// What control publishes after a step.
#[derive(Debug, Clone, Copy)]
pub struct Outputs {
    /// A command per robot id to publish now (None: nothing new for that robot).
    pub commands: [Option<RobotCommand>; MAX_TEAM_SIZE],
    /// The status to publish.
    pub status: ControlStatus,
}

/// The control state machine.
#[derive(Debug)]
pub struct Control {
    cfg: ControlConfig,
    started_ns: u64,
    ready: bool,
    mode: ControlMode,
    /// The emergency stop is latched: every robot stopped until [`Control::release`].
    latched: bool,
    /// Control took over from a stale strategy and has not handed back yet. A referee stop
    /// or a kickoff in between does not hand back: only `handback_commands` fresh commands
    /// in a row do, counted in every mode.
    taken_over: bool,
    fresh_in_a_row: u32,
    last_team: Option<TeamCommand>,
    /// Last wheel speeds sent per robot and when, for the acceleration limit.
    last_sent: [([f32; 2], u64); MAX_TEAM_SIZE],
    status: ControlStatus,
}

impl Control {
    /// Control starting at `now_ns`.
    pub fn new(cfg: ControlConfig, now_ns: u64) -> Control {
        Control {
            cfg,
            started_ns: now_ns,
            ready: false,
            mode: ControlMode::Connecting,
            latched: false,
            taken_over: false,
            fresh_in_a_row: 0,
            last_team: None,
            last_sent: [([0.0; 2], now_ns); MAX_TEAM_SIZE],
            status: ControlStatus::default(),
        }
    }

    /// The current mode.
    pub fn mode(&self) -> ControlMode {
        self.mode
    }

    /// Which robots have a live, connected link: bit i for robot i.
    pub fn link_up_mask(&self, now_ns: u64, links: &[Option<LinkStatus>; MAX_TEAM_SIZE]) -> u8 {
        let mut mask = 0u8;
        for (i, l) in links.iter().enumerate().take(self.cfg.team_size) {
            if let Some(l) = l {
                let live = now_ns.saturating_sub(l.t_ns) <= LINK_STATUS_TIMEOUT_NS;
                if live && LinkState::from_u8(l.state) == LinkState::Connected {
                    mask |= 1 << i;
                }
            }
        }
        mask
    }

    fn all_mask(&self) -> u8 {
        ((1u16 << self.cfg.team_size) - 1) as u8
    }

    /// Young enough to forward: within both the staleness limit and `max_command_age`.
    fn is_fresh(&self, t: &TeamCommand, now_ns: u64) -> bool {
        let limit = self.cfg.stale_after_ns.min(self.cfg.max_command_age_ns);
        now_ns.saturating_sub(t.stamp.capture_ns) <= limit
    }

    /// One step: on a new team command or on the supervision tick.
    pub fn step(&mut self, now_ns: u64, inputs: &Inputs) -> Outputs {
        let link_up = self.link_up_mask(now_ns, &inputs.links);
        if !self.ready
            && (link_up == self.all_mask()
                || now_ns.saturating_sub(self.started_ns) >= self.cfg.link_wait_timeout_ns)
        {
            self.ready = true;
        }
        let new_team = inputs.team.filter(|t| self.is_fresh(t, now_ns));
        if inputs.team.is_some() && new_team.is_none() {
            self.status.stale_dropped += 1;
        }
        if let Some(t) = inputs.team {
            self.last_team = Some(t);
        }
        let playing = inputs
            .game
            .map(|g| GamePhase::from_u8(g.phase) == GamePhase::Play)
            .unwrap_or(false);
        let strategy_fresh = self.last_team.is_some_and(|t| self.is_fresh(&t, now_ns));

        // The hand-back after a takeover: fresh commands in a row, whatever the mode; a stale
        // one breaks the run.
        if self.taken_over {
            match (inputs.team, new_team) {
                (_, Some(_)) => self.fresh_in_a_row += 1,
                (Some(_), None) => self.fresh_in_a_row = 0,
                (None, None) => {}
            }
            if self.fresh_in_a_row >= self.cfg.handback_commands {
                self.taken_over = false;
            }
        }
        self.mode = if self.latched {
            ControlMode::EStop
        } else if !self.ready {
            ControlMode::Connecting
        } else if !playing {
            ControlMode::Stopped
        } else if !strategy_fresh {
            // A takeover from strategy's play is counted (not waiting for its first commands).
            if !self.taken_over && self.mode == ControlMode::Strategy {
                self.status.takeovers += 1;
            }
            self.taken_over = true;
            self.fresh_in_a_row = 0;
            ControlMode::Safe
        } else if self.taken_over {
            ControlMode::Safe
        } else {
            // Play starts (after connecting, a stop or a released emergency stop) on fresh
            // commands.
            ControlMode::Strategy
        };

        let in_play = if self.ready { link_up } else { 0 };
        let mut commands = [None; MAX_TEAM_SIZE];
        let newest_stamp = self.last_team.map(|t| t.stamp).unwrap_or_default();
        for (id, slot) in commands.iter_mut().enumerate().take(self.cfg.team_size) {
            let forward = match (self.mode, new_team) {
                (ControlMode::Strategy, Some(t)) if in_play & (1 << id) != 0 => Some(t),
                _ => None,
            };
            *slot = match forward {
                Some(t) => {
                    let w = t.robots[id];
                    let (wheels, role) = if w.active == 1 {
                        ([w.left_mm_s, w.right_mm_s], w.role)
                    } else {
                        ([0.0; 2], Role::None as u8)
                    };
                    Some(self.limited(id, now_ns, t.stamp, wheels, role))
                }
                // Every mode other than forwarding: a stop, issued on every step so the
                // transmitter always holds a fresh one, except while strategy's commands
                // are being forwarded (then only new team commands produce output).
                None if self.mode != ControlMode::Strategy || in_play & (1 << id) == 0 => {
                    Some(self.stop(id, now_ns, newest_stamp))
                }
                None => None,
            };
        }
        self.status.t_ns = now_ns;
        self.status.ticks += 1;
        self.status.mode = self.mode as u8;
        self.status.ready = self.ready as u8;
        self.status.in_play_mask = in_play;
        self.status.link_up_mask = link_up;
        self.status.estop_latched = self.latched as u8;
        Outputs {
            commands,
            status: self.status,
        }
    }

    /// Emergency stop: every robot stopped, from this step on, until [`Control::release`].
    pub fn estop(&mut self) {
        self.latched = true;
        self.mode = ControlMode::EStop;
    }

    /// The emergency stop was released (the latch is gone): from the next step control plays
    /// again by its usual rules, with fresh commands only.
    pub fn release(&mut self) {
        self.latched = false;
    }

    /// Whether the emergency stop is latched.
    pub fn latched(&self) -> bool {
        self.latched
    }

    fn stop(&mut self, id: usize, now_ns: u64, stamp: HopStamp) -> RobotCommand {
        self.last_sent[id] = ([0.0; 2], now_ns);
        RobotCommand {
            stamp: HopStamp {
                recv_ns: now_ns,
                publish_ns: 0,
                ..stamp
            },
            left_mm_s: 0.0,
            right_mm_s: 0.0,
            robot_id: id as u8,
            mode: self.mode as u8,
            role: Role::None as u8,
            _reserved: [0; 5],
        }
    }

    fn limited(
        &mut self,
        id: usize,
        now_ns: u64,
        stamp: HopStamp,
        wheels: [f32; 2],
        role: u8,
    ) -> RobotCommand {
        let wheels = limit_speed(wheels, self.cfg.max_speed_mm_s);
        let (prev, t_prev) = self.last_sent[id];
        let dt_s = (now_ns.saturating_sub(t_prev) as f32 * 1e-9).min(0.1);
        let wheels = limit_accel(prev, wheels, self.cfg.max_accel_mm_s2 * dt_s);
        self.last_sent[id] = (wheels, now_ns);
        RobotCommand {
            stamp: HopStamp {
                recv_ns: now_ns,
                publish_ns: 0,
                ..stamp
            },
            left_mm_s: wheels[0],
            right_mm_s: wheels[1],
            robot_id: id as u8,
            mode: self.mode as u8,
            role,
            _reserved: [0; 5],
        }
    }
}

/// Scales both wheels by the same factor so the faster one is within `max`: the path's
/// curvature is kept. Non-finite speeds become 0.
pub fn limit_speed(w: [f32; 2], max: f32) -> [f32; 2] {
    let w = w.map(|v| if v.is_finite() { v } else { 0.0 });
    let peak = w[0].abs().max(w[1].abs());
    if peak > max && peak > 0.0 {
        let k = max / peak;
        [w[0] * k, w[1] * k]
    } else {
        w
    }
}

/// Moves from `prev` towards `target` by at most `max_step` per wheel, scaling both wheels'
/// changes by the same factor.
pub fn limit_accel(prev: [f32; 2], target: [f32; 2], max_step: f32) -> [f32; 2] {
    let d = [target[0] - prev[0], target[1] - prev[1]];
    let peak = d[0].abs().max(d[1].abs());
    if peak > max_step && peak > 0.0 {
        let k = max_step / peak;
        [prev[0] + d[0] * k, prev[1] + d[1] * k]
    } else {
        target
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::WheelCommand;

    const MS: u64 = 1_000_000;

    fn cfg() -> ControlConfig {
        ControlConfig {
            team_size: 2,
            max_command_age_ns: 100 * MS,
            stale_after_ns: 50 * MS,
            handback_commands: 3,
            link_wait_timeout_ns: 1000 * MS,
            max_speed_mm_s: 1000.0,
            max_accel_mm_s2: 1e9,
        }
    }

    fn link(id: u8, t: u64, up: bool) -> Option<LinkStatus> {
        Some(LinkStatus {
            t_ns: t,
            robot_id: id,
            state: if up {
                LinkState::Connected
            } else {
                LinkState::Lost
            } as u8,
            ..Default::default()
        })
    }

    fn team(capture: u64, speed: f32) -> TeamCommand {
        let mut t = TeamCommand::default();
        t.stamp.frame_no = capture / MS;
        t.stamp.capture_ns = capture;
        for r in t.robots.iter_mut() {
            *r = WheelCommand {
                left_mm_s: speed,
                right_mm_s: speed,
                role: Role::Attacker as u8,
                active: 1,
                _reserved: [0; 2],
            };
        }
        t
    }

    fn play() -> Option<GameState> {
        Some(GameState {
            phase: GamePhase::Play as u8,
            ..Default::default()
        })
    }

    fn inputs(now: u64, team_cmd: Option<TeamCommand>, up: [bool; 2]) -> Inputs {
        let mut links = [None; MAX_TEAM_SIZE];
        links[0] = link(0, now, up[0]);
        links[1] = link(1, now, up[1]);
        Inputs {
            team: team_cmd,
            game: play(),
            links,
        }
    }

    #[test]
    fn waits_for_links_then_forwards() {
        let mut c = Control::new(cfg(), 0);
        let o = c.step(
            10 * MS,
            &inputs(10 * MS, Some(team(10 * MS, 100.0)), [true, false]),
        );
        assert_eq!(c.mode(), ControlMode::Connecting);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 0.0);
        let o = c.step(
            20 * MS,
            &inputs(20 * MS, Some(team(20 * MS, 100.0)), [true, true]),
        );
        assert_eq!(c.mode(), ControlMode::Strategy);
        assert_eq!(o.status.ready, 1);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 100.0);
    }

    #[test]
    fn plays_with_who_is_up_after_the_link_timeout() {
        let mut c = Control::new(cfg(), 0);
        let o = c.step(
            1001 * MS,
            &inputs(1001 * MS, Some(team(1001 * MS, 100.0)), [true, false]),
        );
        assert_eq!(o.status.ready, 1);
        assert_eq!(o.status.in_play_mask, 0b01);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 100.0);
        // The robot whose link is down gets a stop, never a drive command.
        assert_eq!(o.commands[1].unwrap().left_mm_s, 0.0);
    }

    #[test]
    fn never_forwards_a_command_older_than_the_limit() {
        let mut c = Control::new(cfg(), 0);
        c.step(
            10 * MS,
            &inputs(10 * MS, Some(team(10 * MS, 100.0)), [true, true]),
        );
        let o = c.step(
            200 * MS,
            &inputs(200 * MS, Some(team(90 * MS, 100.0)), [true, true]),
        );
        assert_eq!(o.commands[0].unwrap().left_mm_s, 0.0);
        assert_eq!(o.status.stale_dropped, 1);
        assert_eq!(c.mode(), ControlMode::Safe);
    }

    #[test]
    fn max_command_age_bounds_forwarding_even_with_a_lax_staleness_limit() {
        let mut lax = cfg();
        lax.stale_after_ns = 150 * MS;
        let mut c = Control::new(lax, 0);
        c.step(
            10 * MS,
            &inputs(10 * MS, Some(team(10 * MS, 100.0)), [true, true]),
        );
        let o = c.step(
            140 * MS,
            &inputs(140 * MS, Some(team(20 * MS, 100.0)), [true, true]),
        );
        assert_eq!(
            o.commands[0].unwrap().left_mm_s,
            0.0,
            "120 ms old > max age 100 ms"
        );
        assert_eq!(o.status.stale_dropped, 1);
    }

    #[test]
    fn takes_over_when_strategy_is_silent_and_hands_back_with_hysteresis() {
        let mut c = Control::new(cfg(), 0);
        c.step(
            10 * MS,
            &inputs(10 * MS, Some(team(10 * MS, 100.0)), [true, true]),
        );
        assert_eq!(c.mode(), ControlMode::Strategy);
        // A supervision tick 70 ms later without a command: stale, take over.
        let o = c.step(80 * MS, &inputs(80 * MS, None, [true, true]));
        assert_eq!(c.mode(), ControlMode::Safe);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 0.0);
        assert_eq!(o.status.takeovers, 1);
        for k in 0..2u64 {
            let t = (100 + k * 17) * MS;
            let o = c.step(t, &inputs(t, Some(team(t, 100.0)), [true, true]));
            assert_eq!(c.mode(), ControlMode::Safe);
            assert_eq!(o.commands[0].unwrap().left_mm_s, 0.0);
        }
        let t = 134 * MS;
        let o = c.step(t, &inputs(t, Some(team(t, 100.0)), [true, true]));
        assert_eq!(c.mode(), ControlMode::Strategy);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 100.0);
    }

    #[test]
    fn a_referee_stop_during_a_takeover_does_not_hand_back() {
        let mut c = Control::new(cfg(), 0);
        c.step(
            10 * MS,
            &inputs(10 * MS, Some(team(10 * MS, 100.0)), [true, true]),
        );
        // Strategy falls silent: take over.
        c.step(80 * MS, &inputs(80 * MS, None, [true, true]));
        assert_eq!(c.mode(), ControlMode::Safe);
        // A goal: the referee stops play, then play resumes. Only one fresh command came in
        // the meantime, so control still holds the robots.
        let mut i = inputs(100 * MS, Some(team(100 * MS, 100.0)), [true, true]);
        i.game = Some(GameState {
            phase: GamePhase::Stop as u8,
            ..Default::default()
        });
        c.step(100 * MS, &i);
        assert_eq!(c.mode(), ControlMode::Stopped);
        let t = 117 * MS;
        let o = c.step(t, &inputs(t, Some(team(t, 100.0)), [true, true]));
        assert_eq!(c.mode(), ControlMode::Safe, "no hand-back through a stop");
        assert_eq!(o.commands[0].unwrap().left_mm_s, 0.0);
        // The third fresh command in a row hands back.
        let t = 134 * MS;
        let o = c.step(t, &inputs(t, Some(team(t, 100.0)), [true, true]));
        assert_eq!(c.mode(), ControlMode::Strategy);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 100.0);
        assert_eq!(o.status.takeovers, 1);
    }

    #[test]
    fn obeys_the_referee() {
        let mut c = Control::new(cfg(), 0);
        let mut i = inputs(10 * MS, Some(team(10 * MS, 100.0)), [true, true]);
        i.game = Some(GameState {
            phase: GamePhase::Stop as u8,
            ..Default::default()
        });
        let o = c.step(10 * MS, &i);
        assert_eq!(c.mode(), ControlMode::Stopped);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 0.0);
        i.game = None;
        c.step(11 * MS, &i);
        assert_eq!(c.mode(), ControlMode::Stopped, "no game state: never drive");
    }

    #[test]
    fn a_dead_transmitter_counts_as_link_down() {
        let c = Control::new(cfg(), 0);
        let mut links = [None; MAX_TEAM_SIZE];
        links[0] = link(0, 0, true);
        assert_eq!(c.link_up_mask(LINK_STATUS_TIMEOUT_NS + 1, &links), 0);
        assert_eq!(c.link_up_mask(LINK_STATUS_TIMEOUT_NS, &links), 1);
    }

    #[test]
    fn limits_keep_curvature_and_bound_acceleration() {
        assert_eq!(limit_speed([2000.0, 1000.0], 1000.0), [1000.0, 500.0]);
        assert_eq!(limit_speed([f32::NAN, 10.0], 1000.0), [0.0, 10.0]);
        assert_eq!(limit_accel([0.0, 0.0], [100.0, 50.0], 10.0), [10.0, 5.0]);
        assert_eq!(limit_accel([0.0, 0.0], [1.0, 1.0], 10.0), [1.0, 1.0]);
    }

    #[test]
    fn estop_holds_until_released_then_plays_on_fresh_commands() {
        let mut c = Control::new(cfg(), 0);
        c.estop();
        for k in 1..=20u64 {
            let t = k * 17 * MS;
            let o = c.step(t, &inputs(t, Some(team(t, 100.0)), [true, true]));
            assert_eq!(c.mode(), ControlMode::EStop);
            assert_eq!(o.status.estop_latched, 1);
            for cmd in o.commands.iter().take(2) {
                let cmd = cmd.unwrap();
                assert_eq!((cmd.left_mm_s, cmd.right_mm_s), (0.0, 0.0));
                assert_eq!(cmd.mode, ControlMode::EStop as u8);
            }
        }
        c.release();
        // Strategy went on deciding during the stop: its next fresh command plays at once,
        // straight to Strategy, not through a takeover.
        let t = 410 * MS;
        let o = c.step(t, &inputs(t, Some(team(t, 100.0)), [true, true]));
        assert_eq!(c.mode(), ControlMode::Strategy);
        assert_eq!(o.status.estop_latched, 0);
        assert_eq!(o.commands[0].unwrap().left_mm_s, 100.0);
        assert_eq!(o.status.takeovers, 0);
    }
}
