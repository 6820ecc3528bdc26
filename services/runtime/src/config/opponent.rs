//! [`OpponentKind`]: the opposing team's built-in strategy, as `match.opponent` in the config,
//! `--opponent` on the command line and the name in reports spell it. field-sim plays it.

use core::fmt;
use core::str::FromStr;

use serde::{Deserialize, Serialize};

/// The opposing team's built-in strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum OpponentKind {
    /// Stands at its kickoff positions.
    Still,
    /// Ball chaser with a goalie (stands in for Lingo).
    Basic,
    /// Roles, fixed formation, positioning and shooting.
    RuleBased,
    /// Attacks down one wing (our left) with a chaser and a winger.
    Wing,
    /// Our own strategy with the fixed normal formation and middle defender.
    Mirror,
    /// Parks in front of its goal: a wall of robots, a chaser that clears, no attack.
    Wall,
    /// Every field robot goes for the ball; only the goalie holds a position.
    Swarm,
}

impl OpponentKind {
    /// How many kinds there are: an exhaustive match, so a new kind does not compile until
    /// it is counted here, and then not until it is listed in [`OpponentKind::ALL`].
    const COUNT: usize = match OpponentKind::Still {
        OpponentKind::Still
        | OpponentKind::Basic
        | OpponentKind::RuleBased
        | OpponentKind::Wing
        | OpponentKind::Mirror
        | OpponentKind::Wall
        | OpponentKind::Swarm => 7,
    };

    /// Every kind, in declaration order.
    pub const ALL: [OpponentKind; OpponentKind::COUNT] = [
        OpponentKind::Still,
        OpponentKind::Basic,
        OpponentKind::RuleBased,
        OpponentKind::Wing,
        OpponentKind::Mirror,
        OpponentKind::Wall,
        OpponentKind::Swarm,
    ];

    /// The spelling in the config, on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            OpponentKind::Still => "still",
            OpponentKind::Basic => "basic",
            OpponentKind::RuleBased => "rule-based",
            OpponentKind::Wing => "wing",
            OpponentKind::Mirror => "mirror",
            OpponentKind::Wall => "wall",
            OpponentKind::Swarm => "swarm",
        }
    }
}

// `ALL` holds each kind once, in declaration order.
const _: () = {
    let mut i = 0;
    while i < OpponentKind::ALL.len() {
        assert!(
            OpponentKind::ALL[i] as usize == i,
            "OpponentKind::ALL is in order"
        );
        i += 1;
    }
};

impl fmt::Display for OpponentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An opponent name that is not one of [`OpponentKind::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown opponent `{0}`: expected one of {names}",
    names = OpponentKind::ALL.map(OpponentKind::name).join(", ")
)]
pub struct UnknownOpponent(pub String);

impl FromStr for OpponentKind {
    type Err = UnknownOpponent;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        OpponentKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownOpponent(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_names() {
        assert_eq!("still".parse::<OpponentKind>(), Ok(OpponentKind::Still));
        assert_eq!("basic".parse::<OpponentKind>(), Ok(OpponentKind::Basic));
        assert!("Basic".parse::<OpponentKind>().is_err());
        for k in OpponentKind::ALL {
            assert_eq!(k.to_string().parse::<OpponentKind>(), Ok(k));
        }
    }

    #[test]
    fn config_command_line_and_reports_spell_it_alike() {
        use clap::ValueEnum as _;
        for k in OpponentKind::ALL {
            let serde = serde_json::to_string(&k).unwrap();
            assert_eq!(serde, format!("\"{}\"", k.name()));
            assert_eq!(k.to_possible_value().unwrap().get_name(), k.name());
        }
        assert_eq!(OpponentKind::value_variants(), OpponentKind::ALL);
    }
}
