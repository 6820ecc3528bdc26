//! The harness of the opponents' behaviour tests.

use shared_types::{GamePhase, MAX_TEAM_SIZE};

use super::OpponentKind;
use crate::physics::Team;
use crate::world::{World, WorldConfig};

/// Plays `seconds` of `kind` (5 a side, world seed `seed`) against our team standing still,
/// in the live stack's 2 ms steps, calls `each` with the world after every step in Play, and
/// returns the goals `kind` scored: the harness of the opponents' behaviour tests.
pub(crate) fn against_still(
    kind: OpponentKind,
    seed: u64,
    seconds: u32,
    mut each: impl FnMut(&World),
) -> u32 {
    let mut world = World::new(WorldConfig::new(5, kind, seed)).unwrap();
    world.set_team_ready(true);
    let mut goals = 0;
    for _ in 0..seconds * 500 {
        let ev = world.step(2e-3, &[[0.0; 2]; MAX_TEAM_SIZE]);
        goals += u32::from(ev.goal == Some(Team::Them));
        if world.phase() == GamePhase::Play {
            each(&world);
        }
    }
    goals
}

/// The mean of the samples `sample` gives (through its second argument) after each step of
/// [`against_still`], and the goals `kind` scored.
pub(crate) fn mean_against_still(
    kind: OpponentKind,
    seed: u64,
    seconds: u32,
    mut sample: impl FnMut(&World, &mut dyn FnMut(f32)),
) -> (f32, u32) {
    let (mut sum, mut count) = (0.0f64, 0u64);
    let goals = against_still(kind, seed, seconds, |world| {
        sample(world, &mut |v| {
            sum += f64::from(v);
            count += 1;
        })
    });
    ((sum / count.max(1) as f64) as f32, goals)
}
