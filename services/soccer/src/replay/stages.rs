//! Strategy and control replayed from a recording: each recorded wake-up
//! ([`StageInputs`]) fed to a fresh stage ([`runtime::stage::replay_wake`]) on exactly the
//! messages it names, with no IPC; what the stage sends is captured for the comparison.

use runtime::config::StackConfig;
use runtime::stage::{replay_wake, Captured, Feed, Stage};
use shared_types::services as names;
use shared_types::{
    ControlStatus, Detections, EStop, GameState, Identified, InputUse, LinkStatus, RobotCommand,
    StageInputs, TeamCommand, MAX_TEAM_SIZE,
};

use super::log::{Log, Topic};
use super::StageResult;

/// One output topic of a replayed stage: what the replay sent, in order, as raw payloads.
pub struct Output {
    /// The topic it is compared with.
    pub topic: String,
    /// What the replay sent.
    pub replayed: Vec<Vec<u8>>,
}

/// A stage's replay.
pub struct Replayed {
    /// What the report says of it.
    pub result: StageResult,
    /// What it sent, per output topic.
    pub outputs: Vec<Output>,
}

/// The messages of a side input, by id, and the feed the stage reads them from.
struct Side<T> {
    topic: Topic<T>,
    feed: Feed<T>,
    in_force: u64,
}

/// A side input's feeding, whatever its payload.
trait Feeding {
    /// Before a wake-up that used `u`: the messages it took, if they are not in force yet.
    fn feed(&mut self, u: &InputUse) -> Result<(), String>;
}

impl<T: recorder::Message + Identified> Feeding for Side<T> {
    fn feed(&mut self, u: &InputUse) -> Result<(), String> {
        if u.id == 0 || u.id == self.in_force {
            return Ok(());
        }
        // A value taken in an earlier wake-up that handled nothing is in force now: one.
        let n = u.taken.max(1) as usize;
        for v in self.topic.ending_at(u.id, n)? {
            self.feed.push(v);
        }
        self.in_force = u.id;
        Ok(())
    }
}

/// A side input of a new stage instance: its feeding (nothing in force) and its feed.
fn side<T: recorder::Message + Identified + 'static>(
    log: &Log<'_>,
    topic: &str,
) -> (Box<dyn Feeding>, Feed<T>) {
    let feed = Feed::default();
    (
        Box::new(Side {
            topic: log.topic::<T>(topic),
            feed: feed.clone(),
            in_force: 0,
        }),
        feed,
    )
}

/// Replays every recorded wake-up of the stage `name` (its stamps on
/// `soccer/<name>/inputs`): `make` builds a fresh stage on new feeds for each instance,
/// returning it with its side inputs' feedings in slot order; `main` is its main input.
fn replay_stage<S, M>(name: &'static str, log: &Log, main: &Topic<S::In>, mut make: M) -> Replayed
where
    S: Stage,
    S::In: recorder::Message + Identified,
    M: FnMut() -> Result<(S, Vec<Box<dyn Feeding>>), String>,
{
    let mut r = StageResult {
        stage: name,
        wakeups: 0,
        instances: 0,
        diverged: 0,
        first_divergence: None,
        stopped: None,
    };
    r.stopped = replay_records(&mut r, log, main, &mut make).err();
    Replayed {
        result: r,
        outputs: Vec::new(),
    }
}

fn replay_records<S, M>(
    r: &mut StageResult,
    log: &Log,
    main: &Topic<S::In>,
    make: &mut M,
) -> Result<(), String>
where
    S: Stage,
    S::In: recorder::Message + Identified,
    M: FnMut() -> Result<(S, Vec<Box<dyn Feeding>>), String>,
{
    let name = r.stage;
    let records = log.messages::<StageInputs>(&names::stage_inputs(name));
    let mut current: Option<(S, Vec<Box<dyn Feeding>>)> = None;
    let mut started = 0;
    let mut last_seq = 0;
    for rec in &records {
        if current.is_none() || rec.started_ns != started {
            if rec.seq != 1 {
                return Err(format!(
                    "{name}'s wake-up {} of the instance started at {} ns is the first in the recording: the recording began after {name} started",
                    rec.seq, rec.started_ns
                ));
            }
            let (mut stage, feeds) = make()?;
            stage.on_start(rec.started_ns);
            current = Some((stage, feeds));
            started = rec.started_ns;
            r.instances += 1;
        } else if rec.seq != last_seq + 1 {
            return Err(format!(
                "{name}'s wake-ups {}..{} are not in the recording",
                last_seq + 1,
                rec.seq - 1
            ));
        }
        last_seq = rec.seq;
        let Some((stage, feeds)) = current.as_mut() else {
            break;
        };
        let fed = feeds
            .iter_mut()
            .zip(rec.side.iter().take(usize::from(rec.inputs)))
            .try_for_each(|(f, u)| f.feed(u));
        let input = match (fed, rec.main.taken) {
            (Err(e), _) => Err(e),
            (Ok(()), 0) => Ok(None),
            (Ok(()), _) => main.by_id(rec.main.id).map(|v| Some((v, rec.main.skipped))),
        };
        let input = input
            .map_err(|e| format!("{name}'s wake-up {} (at {} ns): {e}", rec.seq, rec.wake_ns))?;
        let used = replay_wake(stage, rec, input);
        r.wakeups += 1;
        if used != *rec {
            r.diverged += 1;
            if r.first_divergence.is_none() {
                r.first_divergence = Some(format!(
                    "{name}'s wake-up {} (at {} ns) used other inputs in the replay: recorded {rec:?}, replayed {used:?}",
                    rec.seq, rec.wake_ns
                ));
            }
        }
    }
    Ok(())
}

fn output<T: recorder::Message>(topic: String, c: &Captured<T>) -> Output {
    Output {
        topic,
        replayed: c.items().iter().map(super::log::raw).collect(),
    }
}

/// Strategy, on the recorded detections, game states and control statuses.
pub fn strategy(cfg: &StackConfig, log: &Log) -> Replayed {
    let out = Captured::<TeamCommand>::default();
    let main = log.topic::<Detections>(names::DETECTIONS);
    // Each instance loads the policy afresh, as a restarted strategy does.
    let make = || {
        let (game, game_feed) = side::<GameState>(log, names::GAME_STATE);
        let (control, control_feed) = side::<ControlStatus>(log, names::CONTROL_STATUS);
        let policy = strategy::deploy::load(cfg).map_err(|e| e.to_string())?;
        let stage = strategy::service::StrategyStage::new(
            cfg,
            policy,
            Box::new(game_feed),
            Box::new(control_feed),
            Box::new(out.clone()),
        )
        .map_err(|e| e.to_string())?;
        Ok((stage, vec![game, control]))
    };
    let mut r = replay_stage("strategy", log, &main, make);
    r.outputs = vec![output(names::TEAM_COMMAND.to_string(), &out)];
    r
}

/// Control, on the recorded team commands, game states, emergency stops and link statuses.
pub fn control(cfg: &StackConfig, log: &Log) -> Replayed {
    let team_size = cfg.game.team_size.min(MAX_TEAM_SIZE);
    let commands: Vec<Captured<RobotCommand>> =
        (0..team_size).map(|_| Captured::default()).collect();
    let status = Captured::<ControlStatus>::default();
    let main = log.topic::<TeamCommand>(names::TEAM_COMMAND);
    let make = || {
        let (game, game_feed) = side::<GameState>(log, names::GAME_STATE);
        let (estop, estop_feed) = side::<EStop>(log, names::ESTOP);
        let mut feeds = vec![game, estop];
        let mut links: Vec<Box<dyn runtime::stage::Source<LinkStatus>>> = Vec::new();
        for id in 0..team_size as u8 {
            let (l, feed) = side::<LinkStatus>(log, &names::link_status(id));
            feeds.push(l);
            links.push(Box::new(feed));
        }
        let ports = control::service::Ports {
            game: Box::new(game_feed),
            links,
            estop: Box::new(estop_feed),
            commands: commands
                .iter()
                .map(|c| Box::new(c.clone()) as Box<dyn runtime::stage::Sink<RobotCommand>>)
                .collect(),
            status: Box::new(status.clone()),
        };
        Ok((control::service::ControlStage::new(cfg, ports), feeds))
    };
    let mut r = replay_stage("control", log, &main, make);
    r.outputs = commands
        .iter()
        .enumerate()
        .map(|(id, c)| output(names::robot_command(id as u8), c))
        .collect();
    r.outputs
        .push(output(names::CONTROL_STATUS.to_string(), &status));
    r
}
