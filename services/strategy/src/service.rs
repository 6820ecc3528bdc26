//! strategy's process: detections in, team commands out, on the stage driver
//! ([`runtime::stage`]). The helpers' formation and the defender's position come from the
//! policy of `[strategy]` ([`crate::deploy`]), consulted after every frame as in the headless
//! trainer.

use std::path::PathBuf;

use runtime::ipc::{Ipc, Qos};
use runtime::service::{BadConfig, Context};
use runtime::stage::{self, Cx, DriverCounts, Sink, Source, Spec, Stage, Wake};
use shared_types::hops;
use shared_types::reports::{ByDefenderPosition, ByFormation, StrategyReport};
use shared_types::services as names;
use shared_types::{ControlStatus, Detections, GameState, TeamCommand};

use crate::learned::FormationPolicy;
use crate::{Strategy, StrategyConfig};

/// What strategy records; the indices below name them.
pub static HOPS: [&str; 3] = [
    hops::VISION_TO_STRATEGY,
    hops::STRATEGY,
    hops::LOOP_STRATEGY_POLL,
];
const H_IN: usize = 0;
const H_PROCESS: usize = 1;
const H_POLL: usize = 2;

/// Strategy's side inputs, in its stamps ([`shared_types::StageInputs::side`]).
pub const INPUT_GAME: usize = 0;
/// Control's status (the in-play mask).
pub const INPUT_CONTROL: usize = 1;

/// How strategy's loop wakes, from `[strategy]`.
pub fn spec(cfg: &runtime::config::StackConfig) -> Spec {
    let s = &cfg.strategy;
    Spec {
        hops: &HOPS,
        loop_hop: Some(H_POLL),
        trigger: stage::Trigger {
            wake: Wake::from_config(s.trigger, s.poll_period_ms, s.deadline_ms),
            tick: None,
        },
        latched_by_estop: false,
        // Replayed from a recording: `soccer replay`.
        stamps: true,
    }
}

/// The strategy stage: one team command per detection message.
pub struct StrategyStage {
    strategy: Strategy,
    policy: FormationPolicy,
    game_in: Box<dyn Source<GameState>>,
    control_in: Box<dyn Source<ControlStatus>>,
    out: Box<dyn Sink<TeamCommand>>,
    game: GameState,
    in_play_mask: u8,
    decided: u64,
    skipped: u64,
    attacker_changes: u64,
    formation_frames: [u64; 3],
    defender_frames: [u64; 3],
    /// Where to save what was learnt at the end, and what saving gave.
    save_to: PathBuf,
    saved: Result<Vec<PathBuf>, String>,
    config: runtime::config::StackConfig,
}

impl StrategyStage {
    /// The stage playing by `policy`, reading game state and control's status from the
    /// sources and writing team commands to `out`.
    pub fn new(
        config: &runtime::config::StackConfig,
        policy: FormationPolicy,
        game_in: Box<dyn Source<GameState>>,
        control_in: Box<dyn Source<ControlStatus>>,
        out: Box<dyn Sink<TeamCommand>>,
    ) -> Result<StrategyStage, Box<dyn std::error::Error>> {
        let strategy_cfg = StrategyConfig {
            geometry: config.geometry(),
            team_size: config.game.team_size,
            max_speed_mm_s: config.control.max_speed_mm_s,
        };
        strategy_cfg.validate()?;
        let mut strategy = Strategy::new(strategy_cfg);
        strategy.set_choice(policy.choice());
        Ok(StrategyStage {
            strategy,
            policy,
            game_in,
            control_in,
            out,
            game: GameState::default(),
            in_play_mask: 0,
            decided: 0,
            skipped: 0,
            attacker_changes: 0,
            formation_frames: [0; 3],
            defender_frames: [0; 3],
            save_to: config.strategy.save_policy.clone(),
            saved: Ok(Vec::new()),
            config: config.clone(),
        })
    }
}

impl Stage for StrategyStage {
    type In = Detections;
    type Report = StrategyReport;

    fn on_wake(&mut self, cx: &mut Cx) {
        if let Some(g) = cx.latest(INPUT_GAME, &mut *self.game_in) {
            self.game = g;
        }
        if let Some(c) = cx.latest(INPUT_CONTROL, &mut *self.control_in) {
            self.in_play_mask = c.in_play_mask;
        }
    }

    fn on_input(&mut self, cx: &mut Cx, det: Detections, skipped: u32) {
        let recv_ns = cx.now_ns();
        self.skipped += u64::from(skipped);
        cx.record(H_IN, recv_ns.saturating_sub(det.stamp.publish_ns));
        let mut cmd = self.strategy.decide(&det, &self.game, self.in_play_mask);
        if self.strategy.attacker_changed() {
            self.attacker_changes += 1;
        }
        // A new formation and defender position only when the attacker changed hands (the
        // policy's rule); they take effect from the next frame.
        let choice = self
            .policy
            .on_frame(&det, &self.game, self.strategy.last_assignment());
        self.strategy.set_choice(choice);
        self.formation_frames[usize::from(cmd.formation).min(2)] += 1;
        self.defender_frames[usize::from(cmd.defender_position).min(2)] += 1;
        cmd.stamp.recv_ns = recv_ns;
        cmd.stamp.publish_ns = cx.clock_ns();
        cx.record(H_PROCESS, cmd.stamp.publish_ns - recv_ns);
        if cx.send(&mut *self.out, cmd).is_some() {
            self.decided += 1;
        }
    }

    fn on_stop(&mut self, _now_ns: u64) -> Result<(), Box<dyn std::error::Error>> {
        if !self.save_to.as_os_str().is_empty() {
            // A failed save is reported (`save_error`), not a failed run.
            self.saved = crate::deploy::save(&self.policy, &self.save_to).map_err(|e| {
                log::error!("strategy.save_policy: {e}");
                e.to_string()
            });
        }
        Ok(())
    }

    fn report(&mut self, counts: &DriverCounts) -> StrategyReport {
        let f = self.formation_frames;
        let d = self.defender_frames;
        StrategyReport {
            counts: counts.stage,
            commands: self.decided,
            detections_skipped: self.skipped,
            deadline_misses: counts.deadline_misses,
            attacker_changes: self.attacker_changes,
            formation_frames: ByFormation {
                attack: f[0],
                normal: f[1],
                defense: f[2],
            },
            defender_position_frames: ByDefenderPosition {
                left: d[0],
                middle: d[1],
                right: d[2],
            },
            policy: crate::deploy::report(&self.config, &self.policy, &self.saved),
        }
    }
}

/// Runs strategy until shutdown.
pub fn run(ctx: &Context) -> Result<StrategyReport, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    runtime::rt::apply(
        &ctx.name,
        runtime::rt::RtRequest::normal_loop(cfg, cfg.strategy.cpu),
    );
    // The policy is refused before any port exists, like a bad config.
    let policy = crate::deploy::load(cfg).map_err(|e| BadConfig(e.to_string()))?;
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let detections = ipc.subscriber::<Detections>(names::DETECTIONS, Qos::STREAM)?;
    let stage = StrategyStage::new(
        cfg,
        policy,
        Box::new(ipc.subscriber::<GameState>(names::GAME_STATE, Qos::STATE)?),
        Box::new(ipc.subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?),
        Box::new(ipc.publisher::<TeamCommand>(names::TEAM_COMMAND, Qos::STREAM)?),
    )?;
    stage::run(ctx, &ipc, spec(cfg), detections, stage)
}
