//! Dynamic task assignment, §2.1 of the paper: attacker, goalie, two helpers, defender, one
//! at a time and in that order, among the robots in play.
//!
//! # The rules, as implemented
//!
//! 1. **Attacker.** Take a frame with its origin at the ball and its x-axis along the line
//!    from the opponent's goal centre through the ball. The *good side* is the half-plane
//!    beyond the frame's y-axis, away from the opponent's goal: robot `r` is on it when
//!    `(r − ball) · (ball − their_goal) > 0`, i.e. the robot is behind the ball as seen from
//!    the goal it attacks. The robot on the good side closest to the ball is the attacker;
//!    if no robot is on the good side, the robot closest to the ball is. (A ball exactly on
//!    the opponent's goal centre gives no line; the direction −x is used instead.)
//! 2. **Goalie.** Of the robots left, the one nearest our own goal centre (−x).
//! 3. **Helpers.** The two positions of the current [`Formation`] (see [`helper_positions`])
//!    are filled greedily: of all (free robot, free position) pairs the closest pair is
//!    assigned first, then the remaining position takes the nearest remaining robot. So each
//!    position is taken by the nearest free robot, and one helper (three robots in play) goes
//!    to whichever position is nearer to it.
//! 4. **Defender.** The robot left over goes to the current [`DefenderPosition`] (see
//!    [`defender_target`]).
//!
//! With fewer robots in play the roles are given in that order as far as the robots go
//! (1 robot: attacker; 2: attacker, goalie; 3: + one helper; 4: + two helpers; 5: + defender).
//!
//! **Ties** (equal distances) go to the lowest robot id; between the two helper positions, to
//! the left (+y) one.
//!
//! A robot is *in play* when its bit in `in_play_mask` is set, its id is below the team size,
//! and vision reports it valid with finite coordinates.
//!
//! [`TaskAssigner`] adds what the game loop needs on top of the pure rule [`assign`]: the
//! current formation and defender position (set by the learner), detection of an attacker
//! change, and an optional hysteresis that lets the current attacker keep its role against a
//! challenger that is only marginally closer, and keep the good side while only marginally
//! off it (0 by default: the paper's rule exactly).

use shared_types::{
    DefenderPosition, Detections, FieldGeometry, Formation, Role, MAX_TEAM_SIZE, ROBOT_SIZE_MM,
};

use crate::geom::{clamp_to_field, clampf, out_of_own_goal_area, Vec2, WALL_MARGIN_MM};

/// Lateral distance of each helper from the attacker, as a fraction of the field width
/// (450 mm on the 5-vs-5 field, 325 mm on the 3-vs-3 field).
pub const HELPER_LATERAL_FRACTION: f32 = 0.25;

/// Distance of the defender's line in front of our goal area's front edge, measured from the
/// edge to the robot centre (a robot's side plus 25 mm).
pub const DEFENDER_LINE_GAP_MM: f32 = ROBOT_SIZE_MM + 25.0;

/// Lateral position of the left and right defender spots, as a fraction of half the goal
/// area's width (±300 mm on the 5-vs-5 field, ±262.5 mm on 3-vs-3).
pub const DEFENDER_SIDE_FRACTION: f32 = 0.75;

/// Clearance kept between a helper or defender target and our goal area.
pub const GOAL_AREA_MARGIN_MM: f32 = ROBOT_SIZE_MM / 2.0 + 15.0;

/// What the assignment sees: the ball and our robots in play.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    /// The ball (must be finite; a non-finite ball is taken to be at the centre spot).
    pub ball: Vec2,
    /// Our robots by id: `Some(position)` when in play, `None` when not.
    pub ours: [Option<Vec2>; MAX_TEAM_SIZE],
}

impl Scene {
    /// The scene of one detection message: the ball as given, our robots in play by the
    /// rule in the module docs. `team_size` above [`MAX_TEAM_SIZE`] counts as the maximum.
    pub fn from_detections(
        det: &Detections,
        in_play_mask: u8,
        team_size: usize,
        ball: Vec2,
    ) -> Scene {
        let mut ours = [None; MAX_TEAM_SIZE];
        for (id, slot) in ours
            .iter_mut()
            .enumerate()
            .take(team_size.min(MAX_TEAM_SIZE))
        {
            let r = &det.ours[id];
            let p = Vec2::new(r.x_mm, r.y_mm);
            if in_play_mask & (1 << id) != 0 && r.valid != 0 && p.is_finite() {
                *slot = Some(p);
            }
        }
        Scene { ball, ours }
    }

    /// Number of robots in play.
    pub fn in_play_count(&self) -> usize {
        self.ours.iter().filter(|p| p.is_some()).count()
    }
}

/// The result of one assignment. Fixed size, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assignment {
    /// Role per robot id ([`Role::None`] for robots not in play).
    pub roles: [Role; MAX_TEAM_SIZE],
    /// Target position per robot id, for helpers and the defender (`None` for the others,
    /// whose behaviours compute their own targets from the ball).
    pub targets: [Option<Vec2>; MAX_TEAM_SIZE],
    /// The attacker's id.
    pub attacker: Option<u8>,
    /// The goalie's id.
    pub goalie: Option<u8>,
    /// The helpers' ids: `[0]` at the left (+y) position, `[1]` at the right (−y) one.
    pub helpers: [Option<u8>; 2],
    /// The defender's id.
    pub defender: Option<u8>,
    /// The formation the helper targets were computed for.
    pub formation: Formation,
    /// The defender position the defender target was computed for.
    pub defender_position: DefenderPosition,
}

impl Assignment {
    /// Nobody in play.
    pub const fn empty(formation: Formation, defender_position: DefenderPosition) -> Assignment {
        Assignment {
            roles: [Role::None; MAX_TEAM_SIZE],
            targets: [None; MAX_TEAM_SIZE],
            attacker: None,
            goalie: None,
            helpers: [None; 2],
            defender: None,
            formation,
            defender_position,
        }
    }
}

/// How far (mm) `robot` is into the attacker's good side of the ball: its coordinate along
/// the frame's x-axis (from the opponent's goal centre through the ball), origin at the ball.
pub fn good_side_depth(g: &FieldGeometry, ball: Vec2, robot: Vec2) -> f32 {
    let axis = (ball - Vec2::from_array(g.their_goal_mm())).normalized_or(Vec2::new(-1.0, 0.0));
    (robot - ball).dot(axis)
}

/// Whether `robot` is on the attacker's good side of the ball (rule 1 in the module docs).
pub fn on_good_side(g: &FieldGeometry, ball: Vec2, robot: Vec2) -> bool {
    good_side_depth(g, ball, robot) > 0.0
}

/// The two helper positions of `formation` around an attacker at `attacker`, `[left, right]`
/// (left is +y):
///
/// * x: [`Formation::Attack`] half way between the attacker and the opponent's goal line,
///   [`Formation::Normal`] level with the attacker, [`Formation::Defense`] half way between
///   our goal line and the attacker;
/// * y: the attacker's y ± [`HELPER_LATERAL_FRACTION`] × field width. A position that would
///   leave the field folds over to the other side, twice as far out, so both helpers stay
///   on the field and off the attacker's line.
///
/// Both are then clamped into the field (a wall margin) and pushed out of our goal area.
pub fn helper_positions(g: &FieldGeometry, attacker: Vec2, formation: Formation) -> [Vec2; 2] {
    let hl = g.half_length_mm();
    let ax = clampf(attacker.x, -hl, hl);
    let ay = clampf(attacker.y, -g.half_width_mm(), g.half_width_mm());
    let x = match formation {
        Formation::Attack => (ax + hl) / 2.0,
        Formation::Normal => ax,
        Formation::Defense => (ax - hl) / 2.0,
    };
    let off = HELPER_LATERAL_FRACTION * g.width_mm;
    let ymax = g.half_width_mm() - WALL_MARGIN_MM;
    let mut left = ay + off;
    let mut right = ay - off;
    if left > ymax {
        left = ay - 2.0 * off;
    }
    if right < -ymax {
        right = ay + 2.0 * off;
    }
    [Vec2::new(x, left), Vec2::new(x, right)]
        .map(|p| out_of_own_goal_area(g, clamp_to_field(g, p, WALL_MARGIN_MM), GOAL_AREA_MARGIN_MM))
}

/// The x of the defender's line: [`DEFENDER_LINE_GAP_MM`] in front of our goal area
/// (−850 mm on the 5-vs-5 field, −500 mm on 3-vs-3).
pub fn defender_line_x(g: &FieldGeometry) -> f32 {
    -g.half_length_mm() + g.goal_area_depth_mm + DEFENDER_LINE_GAP_MM
}

/// The defender's target for `position` (Fig. 3), all on the line [`defender_line_x`]:
///
/// * [`DefenderPosition::Left`]: y = +[`DEFENDER_SIDE_FRACTION`] × half the goal-area width;
/// * [`DefenderPosition::Right`]: the mirror image, −y;
/// * [`DefenderPosition::Middle`]: where the line from the ball to our goal centre crosses
///   the defender's line, clamped to the goal mouth (±goal width / 2); y = 0 when the ball
///   is level with or behind the line.
pub fn defender_target(g: &FieldGeometry, ball: Vec2, position: DefenderPosition) -> Vec2 {
    let x = defender_line_x(g);
    let side = DEFENDER_SIDE_FRACTION * g.goal_area_width_mm / 2.0;
    let y = match position {
        DefenderPosition::Left => side,
        DefenderPosition::Right => -side,
        DefenderPosition::Middle => {
            let gx = -g.half_length_mm();
            let dx = ball.x - gx;
            if ball.is_finite() && dx > x - gx {
                let t = (x - gx) / dx;
                clampf(ball.y * t, -g.goal_width_mm / 2.0, g.goal_width_mm / 2.0)
            } else {
                0.0
            }
        }
    };
    Vec2::new(x, y)
}

/// The closest robot to `to` among those with `eligible(id)`, lowest id on ties. `bonus`
/// is subtracted from one robot's distance (the incumbent, for hysteresis).
fn closest(
    ours: &[Option<Vec2>; MAX_TEAM_SIZE],
    to: Vec2,
    eligible: impl Fn(usize, Vec2) -> bool,
    bonus: Option<(usize, f32)>,
) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (id, p) in ours.iter().enumerate() {
        let Some(p) = *p else { continue };
        if !eligible(id, p) {
            continue;
        }
        let mut d = p.dist(to);
        if let Some((inc, b)) = bonus {
            if inc == id {
                d -= b;
            }
        }
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((id, d));
        }
    }
    best.map(|(id, _)| id)
}

/// The paper's rule, exactly (no hysteresis). See the module docs.
pub fn assign(
    g: &FieldGeometry,
    scene: &Scene,
    formation: Formation,
    defender_position: DefenderPosition,
) -> Assignment {
    assign_with_incumbent(g, scene, formation, defender_position, None)
}

/// [`assign`] with hysteresis for the current attacker `incumbent = (id, margin_mm)`: its
/// distance to the ball counts `margin_mm` less, and it still counts as on the good side
/// while less than `margin_mm` beyond it.
pub fn assign_with_incumbent(
    g: &FieldGeometry,
    scene: &Scene,
    formation: Formation,
    defender_position: DefenderPosition,
    incumbent: Option<(u8, f32)>,
) -> Assignment {
    let mut out = Assignment::empty(formation, defender_position);
    let ball = if scene.ball.is_finite() {
        scene.ball
    } else {
        Vec2::ZERO
    };
    let ours = &scene.ours;
    let bonus = incumbent
        .filter(|&(_, m)| m.is_finite() && m > 0.0)
        .map(|(id, m)| (id as usize, m));
    let mut taken = [false; MAX_TEAM_SIZE];

    // 1. Attacker. The incumbent also keeps the good side while within the margin of it.
    let good = |id: usize, p: Vec2| match bonus {
        Some((inc, m)) if inc == id => good_side_depth(g, ball, p) > -m,
        _ => on_good_side(g, ball, p),
    };
    let attacker =
        closest(ours, ball, good, bonus).or_else(|| closest(ours, ball, |_, _| true, bonus));
    let Some(att) = attacker else {
        return out;
    };
    taken[att] = true;
    out.roles[att] = Role::Attacker;
    out.attacker = Some(att as u8);

    // 2. Goalie.
    let our_goal = Vec2::from_array(g.our_goal_mm());
    if let Some(gk) = closest(ours, our_goal, |id, _| !taken[id], None) {
        taken[gk] = true;
        out.roles[gk] = Role::Goalie;
        out.goalie = Some(gk as u8);
    }

    // 3. Helpers: closest (robot, position) pair first, then the other position.
    let attacker_pos = ours[att].unwrap_or(ball);
    let spots = helper_positions(g, attacker_pos, formation);
    let mut spot_free = [true; 2];
    for _ in 0..2 {
        let mut best: Option<(usize, usize, f32)> = None;
        for (s, spot) in spots.iter().enumerate() {
            if !spot_free[s] {
                continue;
            }
            if let Some(id) = closest(ours, *spot, |id, _| !taken[id], None) {
                let d = ours[id].map_or(f32::INFINITY, |p| p.dist(*spot));
                let better = match best {
                    None => true,
                    Some((bid, _, bd)) => d < bd || (d == bd && id < bid),
                };
                if better {
                    best = Some((id, s, d));
                }
            }
        }
        let Some((id, s, _)) = best else { break };
        taken[id] = true;
        spot_free[s] = false;
        out.roles[id] = Role::Helper;
        out.targets[id] = Some(spots[s]);
        out.helpers[s] = Some(id as u8);
    }

    // 4. Defender: the robot left over (lowest id if, with more robots than roles, several
    //    are left; cannot happen with MAX_TEAM_SIZE = 5).
    if let Some(id) = (0..MAX_TEAM_SIZE).find(|&id| ours[id].is_some() && !taken[id]) {
        out.roles[id] = Role::Defender;
        out.targets[id] = Some(defender_target(g, ball, defender_position));
        out.defender = Some(id as u8);
    }
    out
}

/// The assignment as the game loop runs it: holds the formation and defender position the
/// learner chose, and remembers the attacker to report changes.
#[derive(Debug, Clone)]
pub struct TaskAssigner {
    geometry: FieldGeometry,
    formation: Formation,
    defender_position: DefenderPosition,
    attacker_hysteresis_mm: f32,
    last_attacker: Option<u8>,
    attacker_changed: bool,
}

impl TaskAssigner {
    /// Normal formation, middle defender, no hysteresis.
    pub fn new(geometry: FieldGeometry) -> TaskAssigner {
        TaskAssigner {
            geometry,
            formation: Formation::Normal,
            defender_position: DefenderPosition::Middle,
            attacker_hysteresis_mm: 0.0,
            last_attacker: None,
            attacker_changed: false,
        }
    }

    /// The formation used from the next assignment on.
    pub fn set_formation(&mut self, formation: Formation) {
        self.formation = formation;
    }

    /// The current formation.
    pub fn formation(&self) -> Formation {
        self.formation
    }

    /// The defender position used from the next assignment on.
    pub fn set_defender_position(&mut self, position: DefenderPosition) {
        self.defender_position = position;
    }

    /// The current defender position.
    pub fn defender_position(&self) -> DefenderPosition {
        self.defender_position
    }

    /// How much closer (mm) a challenger must be than the current attacker to take over.
    /// 0 is the paper's rule; negative or non-finite values count as 0.
    pub fn set_attacker_hysteresis_mm(&mut self, margin_mm: f32) {
        self.attacker_hysteresis_mm = if margin_mm.is_finite() {
            margin_mm.max(0.0)
        } else {
            0.0
        };
    }

    /// Assigns the roles for one scene and updates the attacker-change flag.
    pub fn assign(&mut self, scene: &Scene) -> Assignment {
        let incumbent = self
            .last_attacker
            .map(|id| (id, self.attacker_hysteresis_mm));
        let a = assign_with_incumbent(
            &self.geometry,
            scene,
            self.formation,
            self.defender_position,
            incumbent,
        );
        self.attacker_changed = a.attacker != self.last_attacker;
        self.last_attacker = a.attacker;
        a
    }

    /// Whether the last [`TaskAssigner::assign`] picked a different attacker from the one
    /// before (including gaining or losing one). The learner uses this as an event.
    pub fn attacker_changed(&self) -> bool {
        self.attacker_changed
    }

    /// The attacker of the last assignment.
    pub fn last_attacker(&self) -> Option<u8> {
        self.last_attacker
    }

    /// Forgets the remembered attacker (after a goal or a restart).
    pub fn reset(&mut self) {
        self.last_attacker = None;
        self.attacker_changed = false;
    }
}
