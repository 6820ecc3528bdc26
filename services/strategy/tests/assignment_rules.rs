//! One test per rule of §2.1 (dynamic task assignment), each with a constructed scene on the
//! 5-vs-5 field (half length 1100 mm, half width 900 mm; their goal at +x).

use shared_types::{
    DefenderPosition, Detections, FieldGeometry, Formation, GamePhase, GameState, Role,
    MAX_TEAM_SIZE, NONE_U8,
};
use strategy::assignment::{assign, on_good_side, Assignment, Scene, TaskAssigner};
use strategy::geom::Vec2;
use strategy::{Strategy, StrategyConfig};

const G: FieldGeometry = FieldGeometry::FIVE_A_SIDE;

fn scene(ball: [f32; 2], robots: &[[f32; 2]]) -> Scene {
    let mut ours = [None; MAX_TEAM_SIZE];
    for (slot, r) in ours.iter_mut().zip(robots) {
        *slot = Some(Vec2::from_array(*r));
    }
    Scene {
        ball: Vec2::from_array(ball),
        ours,
    }
}

fn normal(s: &Scene) -> Assignment {
    assign(&G, s, Formation::Normal, DefenderPosition::Middle)
}

fn close(a: Vec2, b: [f32; 2]) -> bool {
    (a.x - b[0]).abs() < 0.01 && (a.y - b[1]).abs() < 0.01
}

fn detections(ball: [f32; 2], robots: &[[f32; 2]]) -> Detections {
    let mut d = Detections {
        calibrated: 1,
        ..Detections::default()
    };
    d.ball.x_mm = ball[0];
    d.ball.y_mm = ball[1];
    d.ball.valid = 1;
    for (i, r) in robots.iter().enumerate() {
        d.ours[i].x_mm = r[0];
        d.ours[i].y_mm = r[1];
        d.ours[i].id = i as u8;
        d.ours[i].valid = 1;
    }
    d
}

fn play() -> GameState {
    GameState {
        phase: GamePhase::Play as u8,
        ..GameState::default()
    }
}

fn roles_of(cmd: &shared_types::TeamCommand) -> [Role; MAX_TEAM_SIZE] {
    cmd.robots.map(|r| Role::from_u8(r.role))
}

/// Rule 1: the robot on the good side closest to the ball is the attacker, even when a robot
/// on the bad side is closer.
#[test]
fn attacker_on_good_side_beats_closer_robot_on_bad_side() {
    // Ball at the centre; robot 0 is 100 mm in front of it (between ball and their goal),
    // robot 1 is 250 mm behind it.
    let s = scene([0.0, 0.0], &[[100.0, 0.0], [-250.0, 0.0]]);
    assert!(!on_good_side(&G, s.ball, Vec2::new(100.0, 0.0)));
    assert!(on_good_side(&G, s.ball, Vec2::new(-250.0, 0.0)));
    let a = normal(&s);
    assert_eq!(a.attacker, Some(1));
    assert_eq!(a.roles[1], Role::Attacker);

    // The frame turns with the line from their goal through the ball: ball near a corner,
    // robot 0 closer but towards their goal along that line, robot 1 farther but behind.
    let ball = [800.0, 600.0];
    let axis = Vec2::new(800.0 - 1100.0, 600.0).normalized_or(Vec2::ZERO);
    let front = Vec2::from_array(ball) - axis * 80.0;
    let back = Vec2::from_array(ball) + axis * 150.0;
    let s = scene(ball, &[front.to_array(), back.to_array()]);
    assert_eq!(normal(&s).attacker, Some(1));
}

/// Rule 1, fallback: with nobody on the good side, the robot closest to the ball attacks.
#[test]
fn no_robot_on_good_side_closest_robot_attacks() {
    let s = scene([0.0, 0.0], &[[300.0, 0.0], [120.0, 80.0], [500.0, -200.0]]);
    for r in s.ours.iter().flatten() {
        assert!(!on_good_side(&G, s.ball, *r));
    }
    assert_eq!(normal(&s).attacker, Some(1));
}

/// Ties go to the lowest id (documented rule).
#[test]
fn attacker_ties_go_to_lowest_id() {
    let s = scene(
        [0.0, 0.0],
        &[[500.0, 0.0], [-200.0, 100.0], [-200.0, -100.0]],
    );
    assert_eq!(normal(&s).attacker, Some(1));
}

/// Rule 2: of the robots left after the attacker, the one nearest our goal is the goalie —
/// and the attacker is never the goalie, even when it is the nearest to our goal.
#[test]
fn goalie_is_nearest_own_goal_and_never_the_attacker() {
    // Ball in front of our goal; robot 0 behind it is both the best attacker and the robot
    // nearest our goal.
    let s = scene(
        [-800.0, 0.0],
        &[[-1000.0, 0.0], [0.0, 0.0], [-600.0, 400.0], [500.0, 500.0]],
    );
    let a = normal(&s);
    assert_eq!(a.attacker, Some(0));
    assert_eq!(a.goalie, Some(2));
    assert_eq!(a.roles[2], Role::Goalie);
    assert_ne!(a.roles[0], Role::Goalie);
}

/// Rule 3: helpers at the two positions of each formation (Fig. 2), each position taken by
/// the nearest free robot.
#[test]
fn helpers_take_the_formation_positions_nearest_free_robot_each() {
    // Attacker 0 at (0, 100) behind the ball; goalie 1 at our goal. Free robots 2 and 3:
    // robot 2 near the right (−y) spot, robot 3 near the left (+y) spot, so id order would
    // get it wrong. Helper offset is a quarter of the field width: 450 mm.
    let expected = [
        (Formation::Attack, [[550.0, 550.0], [550.0, -350.0]]),
        (Formation::Normal, [[0.0, 550.0], [0.0, -350.0]]),
        (Formation::Defense, [[-550.0, 550.0], [-550.0, -350.0]]),
    ];
    for (formation, [left, right]) in expected {
        let s = scene(
            [150.0, 100.0],
            &[
                [0.0, 100.0],
                [-1000.0, 0.0],
                [right[0] + 60.0, right[1] - 40.0],
                [left[0] - 50.0, left[1] + 30.0],
            ],
        );
        let a = assign(&G, &s, formation, DefenderPosition::Middle);
        assert_eq!(a.attacker, Some(0), "{formation:?}");
        assert_eq!(a.goalie, Some(1), "{formation:?}");
        assert_eq!(a.helpers, [Some(3), Some(2)], "{formation:?}");
        assert_eq!(a.roles[2], Role::Helper);
        assert_eq!(a.roles[3], Role::Helper);
        assert!(
            close(a.targets[3].unwrap(), left),
            "{formation:?} {:?}",
            a.targets[3]
        );
        assert!(
            close(a.targets[2].unwrap(), right),
            "{formation:?} {:?}",
            a.targets[2]
        );
        assert_eq!(a.formation, formation);
    }
}

/// Rule 3 near a wall: a position that would leave the field folds to the other side.
#[test]
fn helper_position_off_the_field_folds_to_the_other_side() {
    let s = scene(
        [150.0, 750.0],
        &[[0.0, 750.0], [-1000.0, 0.0], [0.0, 0.0], [0.0, -100.0]],
    );
    let a = normal(&s);
    let mut ys: Vec<f32> = a
        .helpers
        .iter()
        .map(|h| a.targets[h.unwrap() as usize].unwrap().y)
        .collect();
    ys.sort_by(f32::total_cmp);
    assert!((ys[0] - (750.0 - 900.0)).abs() < 0.01, "{ys:?}");
    assert!((ys[1] - 300.0).abs() < 0.01, "{ys:?}");
}

/// Rule 3 with one helper (three robots): it goes to the position nearer to it.
#[test]
fn single_helper_takes_the_nearer_position() {
    let s = scene([150.0, 0.0], &[[0.0, 0.0], [-1000.0, 0.0], [100.0, -400.0]]);
    let a = normal(&s);
    assert_eq!(a.helpers, [None, Some(2)]);
    assert!(close(a.targets[2].unwrap(), [0.0, -450.0]));
}

/// Rule 4: the robot left over is the defender, at each of the three positions (Fig. 3) on
/// the line 100 mm in front of our goal area (x = −850 mm).
#[test]
fn defender_takes_each_of_its_three_positions() {
    let robots = [
        [-200.0, 0.0],
        [-1000.0, 0.0],
        [-100.0, 600.0],
        [-100.0, -600.0],
        [-700.0, 50.0],
    ];
    let ball = [-100.0, 500.0];
    // Middle: where the line from the ball to our goal centre crosses x = −850:
    // t = 250 / 1000, y = 500 · 0.25 = 125.
    for (pos, want) in [
        (DefenderPosition::Left, [-850.0, 300.0]),
        (DefenderPosition::Middle, [-850.0, 125.0]),
        (DefenderPosition::Right, [-850.0, -300.0]),
    ] {
        let a = assign(&G, &scene(ball, &robots), Formation::Normal, pos);
        assert_eq!(a.defender, Some(4), "{pos:?}");
        assert_eq!(a.roles[4], Role::Defender);
        assert!(
            close(a.targets[4].unwrap(), want),
            "{pos:?}: {:?}",
            a.targets[4]
        );
        assert_eq!(a.defender_position, pos);
    }
    // Middle is clamped to the goal mouth.
    let a = assign(
        &G,
        &scene([-800.0, 800.0], &robots),
        Formation::Normal,
        DefenderPosition::Middle,
    );
    assert!(close(
        a.targets[a.defender.unwrap() as usize].unwrap(),
        [-850.0, 200.0]
    ));
}

/// Robots whose link is down, or whose detection is invalid, are left out and the roles are
/// re-assigned among the rest.
#[test]
fn robots_not_in_play_are_left_out_and_roles_reassigned() {
    let robots = [
        [-200.0, 0.0],
        [-1000.0, 0.0],
        [-100.0, 600.0],
        [-100.0, -600.0],
        [-700.0, 50.0],
    ];
    let mut s = Strategy::new(StrategyConfig {
        geometry: G,
        team_size: 5,
        max_speed_mm_s: 1000.0,
    });
    let det = detections([0.0, 0.0], &robots);
    let all = s.decide(&det, &play(), 0b1_1111);
    assert_eq!(
        roles_of(&all),
        [
            Role::Attacker,
            Role::Goalie,
            Role::Helper,
            Role::Helper,
            Role::Defender
        ]
    );

    // Attacker (0) and goalie (1) lose their links. Robots 2, 3 and 4 are all behind the
    // ball; 2 and 3 are equally close and 2 wins the tie by id. Robot 4 is now nearest our
    // goal: goalie. Robot 3 is the one helper.
    let cmd = s.decide(&det, &play(), 0b1_1100);
    let roles = roles_of(&cmd);
    assert_eq!(roles[0], Role::None);
    assert_eq!(roles[1], Role::None);
    assert_eq!(cmd.robots[0].active, 0);
    assert_eq!(cmd.robots[1].active, 0);
    assert_eq!(
        (cmd.robots[0].left_mm_s, cmd.robots[0].right_mm_s),
        (0.0, 0.0)
    );
    assert_eq!(cmd.attacker, 2);
    assert_eq!(roles[2], Role::Attacker);
    assert_eq!(roles[4], Role::Goalie);
    assert_eq!(roles[3], Role::Helper);
    assert!(s.attacker_changed());

    // An invalid detection leaves a robot out the same way, link up or not.
    let mut det2 = det;
    det2.ours[2].valid = 0;
    let cmd = s.decide(&det2, &play(), 0b1_1111);
    let roles = roles_of(&cmd);
    assert_eq!(roles[2], Role::None);
    assert_eq!(cmd.robots[2].active, 0);
    assert_eq!(roles.iter().filter(|r| **r != Role::None).count(), 4);
    assert_eq!(roles.iter().filter(|r| **r == Role::Helper).count(), 2);
    assert!(!roles.contains(&Role::Defender));
}

/// With fewer robots in play the roles go in the paper's order as far as the robots go.
#[test]
fn team_sizes_one_to_five_assign_roles_in_order() {
    let robots = [
        [-200.0, 0.0],
        [-1000.0, 0.0],
        [-100.0, 600.0],
        [-100.0, -600.0],
        [-700.0, 50.0],
    ];
    let order = [
        Role::Attacker,
        Role::Goalie,
        Role::Helper,
        Role::Helper,
        Role::Defender,
    ];
    for n in 0..=MAX_TEAM_SIZE {
        let mut s = Strategy::new(StrategyConfig {
            geometry: G,
            team_size: n,
            max_speed_mm_s: 1000.0,
        });
        let cmd = s.decide(&detections([0.0, 0.0], &robots), &play(), 0xff);
        let mut roles: Vec<Role> = roles_of(&cmd)
            .into_iter()
            .filter(|r| *r != Role::None)
            .collect();
        roles.sort_by_key(|r| *r as u8);
        let mut want = order[..n].to_vec();
        want.sort_by_key(|r| *r as u8);
        assert_eq!(roles, want, "team size {n}");
        for id in n..MAX_TEAM_SIZE {
            assert_eq!(cmd.robots[id].active, 0, "team size {n}, robot {id}");
        }
        assert_eq!(cmd.attacker, if n == 0 { NONE_U8 } else { 0 });
    }
}

/// The assigner reports attacker changes and applies the formation and defender setters.
#[test]
fn assigner_reports_attacker_changes_and_uses_setters() {
    let mut t = TaskAssigner::new(G);
    let s1 = scene([0.0, 0.0], &[[-100.0, 0.0], [-300.0, 0.0]]);
    let s2 = scene([0.0, 0.0], &[[-300.0, 0.0], [-100.0, 0.0]]);
    assert_eq!(t.assign(&s1).attacker, Some(0));
    assert!(t.attacker_changed());
    t.assign(&s1);
    assert!(!t.attacker_changed());
    assert_eq!(t.assign(&s2).attacker, Some(1));
    assert!(t.attacker_changed());

    t.set_formation(Formation::Attack);
    t.set_defender_position(DefenderPosition::Left);
    let a = t.assign(&s2);
    assert_eq!(
        (a.formation, a.defender_position),
        (Formation::Attack, DefenderPosition::Left)
    );

    // Hysteresis: a challenger only marginally closer does not take over.
    t.set_attacker_hysteresis_mm(50.0);
    let s3 = scene([0.0, 0.0], &[[-100.0, 0.0], [-120.0, 0.0]]);
    assert_eq!(t.assign(&s3).attacker, Some(1));
}
