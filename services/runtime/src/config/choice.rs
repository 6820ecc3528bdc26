//! `[strategy] formation` and `defender_position`: the built-in choice strategy plays by when
//! it has no learnt policy (the paper's Fig. 2 and Fig. 3), as the config spells them.

use serde::{Deserialize, Serialize};

/// The helpers' formation of the built-in choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FormationName {
    /// Helpers half way to the opponent's goal line.
    Attack,
    /// Helpers aligned with the attacker.
    #[default]
    Normal,
    /// Helpers half way between our goal and the attacker.
    Defense,
}

/// The defender's position of the built-in choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DefenderName {
    /// On the left (+y) side of the goal area.
    Left,
    /// Centred on the ball's line to our goal.
    #[default]
    Middle,
    /// On the right (-y) side.
    Right,
}
