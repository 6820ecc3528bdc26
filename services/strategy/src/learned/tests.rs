//! One test per rule of the encoding and of the steps and rewards, with constructed scenes;
//! saving, loading and refusing policy files.

use super::*;
use crate::assignment::Assignment;
use learning::{Learner, ValueFunction};
use shared_types::{
    DefenderPosition, DetectedBall, DetectedRobot, Detections, FieldGeometry, Formation, GamePhase,
    GameState, Role,
};

const G: FieldGeometry = FieldGeometry::FIVE_A_SIDE;

fn det(ball: [f32; 4], theirs: &[[f32; 2]]) -> Detections {
    let mut d = Detections {
        ball: DetectedBall {
            x_mm: ball[0],
            y_mm: ball[1],
            vx_mm_s: ball[2],
            vy_mm_s: ball[3],
            valid: 1,
            ..DetectedBall::default()
        },
        calibrated: 1,
        ..Detections::default()
    };
    for (slot, p) in d.theirs.iter_mut().zip(theirs) {
        *slot = DetectedRobot {
            x_mm: p[0],
            y_mm: p[1],
            valid: 1,
            ..DetectedRobot::default()
        };
    }
    d
}

#[test]
fn the_state_space_has_864_states_and_every_index_is_reached() {
    assert_eq!(N_STATES, 864);
    let mut seen = vec![false; N_STATES];
    for gx in 0..GRID_X {
        for gy in 0..GRID_Y {
            let x = -1100.0 + (gx as f32 + 0.5) * 2200.0 / 9.0;
            let y = -900.0 + (gy as f32 + 0.5) * 300.0;
            for speed in [100.0, 1000.0] {
                for k in 0..8 {
                    let a = k as f32 * core::f32::consts::FRAC_PI_4;
                    let s = state_index(&G, x, y, speed * a.cos(), speed * a.sin());
                    assert_eq!(s, ((gx * 6 + gy) * 2 + (speed > 250.0) as usize) * 8 + k);
                    seen[s] = true;
                }
            }
        }
    }
    assert!(seen.iter().all(|s| *s));
}

#[test]
fn grid_clamps_balls_outside_the_field() {
    assert_eq!(grid_cell(&G, -1200.0, 0.0), (0, 3));
    assert_eq!(grid_cell(&G, 1200.0, -2000.0), (8, 0));
    assert_eq!(grid_cell(&G, f32::NAN, 899.9), (4, 5));
}

#[test]
fn speed_is_bipolar_at_250_mm_s() {
    let slow = state_index(&G, 0.0, 0.0, 249.0, 0.0);
    let fast = state_index(&G, 0.0, 0.0, 250.0, 0.0);
    assert_eq!(fast - slow, DIRECTIONS);
}

#[test]
fn sectors_are_centred_on_multiples_of_45_degrees() {
    assert_eq!(sector(1.0, 0.0), 0);
    assert_eq!(sector(1.0, 0.3), 0);
    assert_eq!(sector(1.0, 1.0), 1);
    assert_eq!(sector(0.0, 1.0), 2);
    assert_eq!(sector(-1.0, 0.0), 4);
    assert_eq!(sector(0.0, -1.0), 6);
    assert_eq!(sector(1.0, -0.3), 0);
    assert_eq!(sector(1.0, -0.5), 7);
    assert_eq!(sector(0.0, 0.0), 0);
    assert_eq!(sector(f32::NAN, 1.0), 0);
}

#[test]
fn the_opponent_closest_to_the_ball_gives_the_cell() {
    // Inner ring: 3 units = 225 mm.
    let d = det([0.0, 0.0, 0.0, 0.0], &[[500.0, 0.0], [0.0, 200.0]]);
    assert_eq!(opponent_action(&d), 2);
    // Outer ring: between 225 and 450 mm.
    let d = det([100.0, 0.0, 0.0, 0.0], &[[-200.0, 0.0], [900.0, 0.0]]);
    assert_eq!(opponent_action(&d), 8 + 4);
    // Beyond 6 units, or nobody.
    let d = det([0.0, 0.0, 0.0, 0.0], &[[451.0, 0.0]]);
    assert_eq!(opponent_action(&d), FAR_CELL);
    assert_eq!(opponent_action(&det([0.0; 4], &[])), FAR_CELL);
    // On the inner radius exactly: inner.
    assert_eq!(ring_cell([0.0, 0.0], [225.0, 0.0]), 0);
    assert_eq!(ring_cell([0.0, 0.0], [450.0, 0.0]), 8);
}

fn assignment(attacker: u8, helpers: [u8; 2], defender: u8) -> Assignment {
    let mut a = Assignment::empty(Formation::Normal, DefenderPosition::Middle);
    a.attacker = Some(attacker);
    a.roles[attacker as usize] = Role::Attacker;
    for h in helpers {
        a.roles[h as usize] = Role::Helper;
    }
    a.roles[defender as usize] = Role::Defender;
    let goalie = (0..5u8)
        .find(|i| *i != attacker && !helpers.contains(i) && *i != defender)
        .unwrap();
    a.roles[goalie as usize] = Role::Goalie;
    a.goalie = Some(goalie);
    a.defender = Some(defender);
    a
}

fn play(score: (u32, u32)) -> GameState {
    GameState {
        phase: GamePhase::Play as u8,
        score_us: score.0,
        score_them: score.1,
        ..GameState::default()
    }
}

fn zsq(learn: bool) -> FormationPolicy {
    let options = PolicyOptions {
        learn,
        explore: false,
        ..PolicyOptions::default()
    };
    FormationPolicy::learning(
        G,
        Algorithm::ZeroSumQLambda,
        &LearnParams::default(),
        options,
    )
    .unwrap()
}

fn q(p: &FormationPolicy, role: LearnerRole, s: usize, a: usize, o: usize) -> f64 {
    match p.learner(role).unwrap() {
        AnyLearner::Zsq(l) => l.values().get(s, a, o),
        _ => unreachable!(),
    }
}

#[test]
fn a_new_action_only_when_the_attacker_moves_to_another_robot() {
    let mut p = zsq(true);
    let d = det([0.0, 0.0, 0.0, 0.0], &[]);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    assert_eq!(
        p.stats().decisions,
        1,
        "the first frame of play starts a step"
    );
    for _ in 0..10 {
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    }
    assert_eq!(p.stats().decisions, 1);
    // Roles among the others change, the attacker stays: no new action.
    p.on_frame(&d, &play((0, 0)), &assignment(1, [2, 4], 3));
    assert_eq!(p.stats().decisions, 1);
    // The attacker moves: a transition and a new action.
    p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    assert_eq!(p.stats().decisions, 2);
    assert_eq!(p.stats().transitions, 1);
    // Outside play nothing happens.
    let stop = GameState {
        phase: GamePhase::Stop as u8,
        ..GameState::default()
    };
    p.on_frame(&d, &stop, &assignment(4, [1, 3], 2));
    assert_eq!(p.stats().decisions, 2);
}

#[test]
fn helpers_earn_half_a_point_when_a_helper_becomes_the_attacker() {
    let mut p = zsq(true);
    let d = det([0.0, 0.0, 0.0, 0.0], &[]);
    let s = encode_state(&G, &d);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let (a_h, a_d) = (p.choice().formation as usize, p.choice().defender as usize);
    // Robot 3 was a helper.
    p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    let alpha = LearnParams::default().alpha;
    assert!((q(&p, LearnerRole::Helpers, s, a_h, FAR_CELL) - alpha * 0.5).abs() < 1e-12);
    assert_eq!(q(&p, LearnerRole::Defender, s, a_d, FAR_CELL), 0.0);
    assert_eq!(p.stats().helper_became_attacker, 1);
}

#[test]
fn the_defender_earns_a_point_when_it_becomes_the_attacker() {
    let mut p = zsq(true);
    let d = det([0.0, 0.0, 0.0, 0.0], &[]);
    let s = encode_state(&G, &d);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let (a_h, a_d) = (p.choice().formation as usize, p.choice().defender as usize);
    p.on_frame(&d, &play((0, 0)), &assignment(2, [3, 4], 1));
    let alpha = LearnParams::default().alpha;
    assert!((q(&p, LearnerRole::Defender, s, a_d, FAR_CELL) - alpha).abs() < 1e-12);
    assert_eq!(q(&p, LearnerRole::Helpers, s, a_h, FAR_CELL), 0.0);
}

#[test]
fn goals_end_the_step_with_the_papers_rewards() {
    let alpha = LearnParams::default().alpha;
    let d = det([0.0, 0.0, 0.0, 0.0], &[]);
    let s = encode_state(&G, &d);
    // A goal for us: helpers +1, defender 0.
    let mut p = zsq(true);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let c = p.choice();
    p.on_frame(&d, &play((1, 0)), &assignment(1, [3, 4], 2));
    assert!((q(&p, LearnerRole::Helpers, s, c.formation as usize, FAR_CELL) - alpha).abs() < 1e-12);
    assert_eq!(
        q(&p, LearnerRole::Defender, s, c.defender as usize, FAR_CELL),
        0.0
    );
    // The next step starts at the next frame of play, without a transition.
    p.on_frame(&d, &play((1, 0)), &assignment(1, [3, 4], 2));
    assert_eq!((p.stats().decisions, p.stats().transitions), (2, 1));
    // A goal against: helpers −1, defender −1.
    let mut p = zsq(true);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let c = p.choice();
    p.on_frame(&d, &play((0, 1)), &assignment(1, [3, 4], 2));
    assert!((q(&p, LearnerRole::Helpers, s, c.formation as usize, FAR_CELL) + alpha).abs() < 1e-12);
    assert!((q(&p, LearnerRole::Defender, s, c.defender as usize, FAR_CELL) + alpha).abs() < 1e-12);
}

#[test]
fn a_fixed_policy_never_changes_and_a_frozen_one_never_learns() {
    let mut f = FormationPolicy::fixed(
        G,
        Choice {
            formation: Formation::Attack,
            defender: DefenderPosition::Left,
        },
    );
    let d = det([0.0; 4], &[]);
    for k in 0..5u8 {
        let c = f.on_frame(
            &d,
            &play((k as u32, 0)),
            &assignment(k, [(k + 1) % 5, (k + 2) % 5], (k + 3) % 5),
        );
        assert_eq!(c.formation, Formation::Attack);
    }
    let mut p = zsq(false);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    p.on_frame(&d, &play((1, 0)), &assignment(3, [1, 4], 2));
    assert_eq!(p.stats().transitions, 0);
    let l = p.learner(LearnerRole::Helpers).unwrap().get_ref();
    assert!(l.values().weights().iter().all(|w| *w == 0.0));
}

#[test]
fn policies_round_trip_and_refuse_another_encoding_or_algorithm() {
    let dir = std::env::temp_dir().join(format!("learned-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut p = zsq(true);
    let d = det([0.0; 4], &[]);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    let files = p.save(&dir, "policy").unwrap();
    assert_eq!(files.len(), 2);
    let mut q = zsq(true);
    q.load(&dir, "policy").unwrap();
    assert_eq!(
        p.learner(LearnerRole::Helpers)
            .unwrap()
            .get_ref()
            .values()
            .weights(),
        q.learner(LearnerRole::Helpers)
            .unwrap()
            .get_ref()
            .values()
            .weights()
    );
    let mut m = FormationPolicy::learning(
        G,
        Algorithm::MinimaxQ,
        &LearnParams::default(),
        PolicyOptions::default(),
    )
    .unwrap();
    assert!(m.load(&dir, "policy").is_err());
    // The helpers' file cannot be loaded as the defender's.
    std::fs::copy(
        dir.join("policy.helpers.json"),
        dir.join("swap.defender.json"),
    )
    .unwrap();
    std::fs::copy(
        dir.join("policy.helpers.json"),
        dir.join("swap.helpers.json"),
    )
    .unwrap();
    assert!(q.load(&dir, "swap").is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_saved_policy_is_found_by_folder_or_base_name_and_knows_its_algorithm() {
    let dir = std::env::temp_dir().join(format!("learned-saved-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut m = FormationPolicy::learning(
        G,
        Algorithm::MinimaxQ,
        &LearnParams::default(),
        PolicyOptions::default(),
    )
    .unwrap();
    let d = det([0.0; 4], &[[100.0, 0.0]]);
    m.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    m.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    m.save(&dir, "policy").unwrap();
    let weights = |p: &FormationPolicy, role| {
        p.learner(role)
            .unwrap()
            .get_ref()
            .values()
            .weights()
            .to_vec()
    };
    for base in [dir.clone(), dir.join("policy")] {
        let q = FormationPolicy::from_saved(
            G,
            &base,
            &LearnParams::default(),
            PolicyOptions::default(),
        )
        .unwrap();
        assert_eq!(q.algo(), Some(Algorithm::MinimaxQ));
        for role in LearnerRole::ALL {
            assert_eq!(weights(&q, role), weights(&m, role));
        }
    }
    // The two files must be of one algorithm: the odd one is named.
    zsq(true).save(&dir, "mixed").unwrap();
    std::fs::copy(
        dir.join("policy.defender.json"),
        dir.join("mixed.defender.json"),
    )
    .unwrap();
    let err = FormationPolicy::from_saved(
        G,
        &dir.join("mixed"),
        &LearnParams::default(),
        PolicyOptions::default(),
    )
    .unwrap_err();
    assert!(err.path.ends_with("mixed.defender.json"), "{err}");
    assert!(matches!(err.error, learning::PolicyError::Algorithm { .. }));
    // A missing file is named too.
    let err = FormationPolicy::from_saved(
        G,
        &dir.join("nothing"),
        &LearnParams::default(),
        PolicyOptions::default(),
    )
    .unwrap_err();
    assert!(err.path.ends_with("nothing.helpers.json"), "{err}");
    assert_eq!(
        policy_paths(&dir.join("x")).map(|p| p.file_name().unwrap().to_owned()),
        ["x.helpers.json", "x.defender.json"].map(std::ffi::OsString::from)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_fixed_policy_counts_its_decision_points() {
    let mut f = FormationPolicy::fixed(G, Choice::DEFAULT);
    let d = det([0.0; 4], &[]);
    f.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    f.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    f.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    let s = f.stats();
    assert_eq!((s.decisions, s.attacker_changes, s.transitions), (2, 1, 0));
    assert_eq!(s.formations, [0, 2, 0]);
    assert_eq!(s.defender_positions, [0, 2, 0]);
    assert_eq!(f.choice(), Choice::DEFAULT);
}
