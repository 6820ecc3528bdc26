//! One test per rule of the encoding and of the steps and rewards, with constructed scenes;
//! saving, loading and refusing policy files.

use super::*;
use crate::assignment::Assignment;
use learning::{Learner, MinOver, ValueFunction};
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

/// A greedy Zero-Sum Q(lambda) policy with the default parameters and these options.
fn zsq_with(options: PolicyOptions) -> FormationPolicy {
    FormationPolicy::learning(
        G,
        Algorithm::ZeroSumQLambda,
        &LearnParams::default(),
        options,
    )
    .unwrap()
}

fn zsq(learn: bool) -> FormationPolicy {
    zsq_with(PolicyOptions {
        learn,
        explore: false,
        ..PolicyOptions::default()
    })
}

fn q(p: &FormationPolicy, role: LearnerRole, s: usize, a: usize, o: usize) -> f64 {
    match p.learner(role).unwrap() {
        AnyLearner::Table(Rule::Zsq(l)) => l.values().get(s, a, o),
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
fn with_goals_only_the_defender_earns_a_goal_for_and_nobody_a_new_attacker() {
    let alpha = LearnParams::default().alpha;
    let d = det([0.0, 0.0, 0.0, 0.0], &[]);
    let s = encode_state(&G, &d);
    let goals = || {
        zsq_with(PolicyOptions {
            explore: false,
            rewards: Rewards::GOALS,
            ..PolicyOptions::default()
        })
    };
    // A goal for us: +1 to both.
    let mut p = goals();
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let c = p.choice();
    p.on_frame(&d, &play((1, 0)), &assignment(1, [3, 4], 2));
    assert!((q(&p, LearnerRole::Helpers, s, c.formation as usize, FAR_CELL) - alpha).abs() < 1e-12);
    assert!((q(&p, LearnerRole::Defender, s, c.defender as usize, FAR_CELL) - alpha).abs() < 1e-12);
    // A helper, then the defender, becomes the attacker: nothing.
    let mut p = goals();
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let c = p.choice();
    p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    p.on_frame(&d, &play((0, 0)), &assignment(2, [1, 4], 3));
    assert_eq!(
        q(&p, LearnerRole::Helpers, s, c.formation as usize, FAR_CELL),
        0.0
    );
    assert_eq!(
        q(&p, LearnerRole::Defender, s, c.defender as usize, FAR_CELL),
        0.0
    );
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
    let l = p.learner(LearnerRole::Helpers).unwrap();
    assert!(l.weights().iter().all(|w| *w == 0.0));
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
        p.learner(LearnerRole::Helpers).unwrap().weights(),
        q.learner(LearnerRole::Helpers).unwrap().weights()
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
    let weights = |p: &FormationPolicy, role| p.learner(role).unwrap().weights().to_vec();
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

#[test]
fn the_tile_coders_input_is_position_over_the_half_field_speed_and_direction() {
    let x = tile_input(&G, 550.0, -450.0, 0.0, -300.0);
    assert_eq!(x, [0.5, -0.5, 300.0, 270.0]);
    // Directions from −22.5° to 337.5°, as the table's sectors; a still ball has 0°.
    assert_eq!(tile_input(&G, 0.0, 0.0, 1.0, 0.0)[3], 0.0);
    assert_eq!(tile_input(&G, 0.0, 0.0, -1.0, 0.0)[3], 180.0);
    assert!((tile_input(&G, 0.0, 0.0, 1.0, -0.3)[3] + 16.7).abs() < 0.1);
    assert!((tile_input(&G, 0.0, 0.0, 1.0, -0.5)[3] - 333.4).abs() < 0.1);
    assert_eq!(
        tile_input(&G, f32::NAN, 0.0, f32::INFINITY, 1.0),
        [0.0, 0.0, 1.0, 90.0]
    );
    // An invalid ball is the still ball at the centre spot, in both codings.
    let mut d = det([300.0, 200.0, 500.0, 0.0], &[]);
    d.ball.valid = 0;
    assert_eq!(
        encode(&G, &d),
        StateInput {
            index: state_index(&G, 0.0, 0.0, 0.0, 0.0),
            tiles: [0.0; 4]
        }
    );
}

#[test]
fn tiling_zero_is_the_table_and_the_other_tilings_are_offset() {
    use learning::Cmac;
    let cmac = Cmac::new(tile_shape(), N_ACTIONS, N_OPPONENT_ACTIONS, 0.0).unwrap();
    assert_eq!(cmac.n_rows(), TILINGS * 10 * 7 * 3 * 9);
    let mut f = learning::Features::new();
    let mut tile0_of_state = std::collections::HashMap::new();
    for gx in 0..GRID_X {
        for gy in 0..GRID_Y {
            // Well inside the cell, away from every tiling's boundary but tiling 0's.
            let x = -1100.0 + (gx as f32 + 0.05) * 2200.0 / 9.0;
            let y = -900.0 + (gy as f32 + 0.05) * 300.0;
            for speed in [10.0, 490.0] {
                for k in 0..8 {
                    let a = (k as f32 * 45.0 - 20.0).to_radians();
                    let (vx, vy) = (speed * a.cos(), speed * a.sin());
                    let s = state_index(&G, x, y, vx, vy);
                    cmac.features(&tile_input(&G, x, y, vx, vy)[..], &mut f);
                    assert_eq!(f.len(), TILINGS);
                    assert_eq!(tile0_of_state.insert(f.rows()[0], s), None, "state {s}");
                }
            }
        }
    }
    assert_eq!(tile0_of_state.len(), N_STATES);
    // Two balls in one table cell, an eighth of a cell apart along x: one tile differs.
    let mut g = learning::Features::new();
    let cell = 2200.0 / 9.0;
    cmac.features(&tile_input(&G, 0.3 * cell, 0.0, 0.0, 0.0)[..], &mut f);
    cmac.features(
        &tile_input(&G, (0.3 + 0.125) * cell, 0.0, 0.0, 0.0)[..],
        &mut g,
    );
    let shared = f.rows().iter().filter(|r| g.rows().contains(r)).count();
    assert_eq!(shared, TILINGS - 1);
}

fn tiles_zsq() -> FormationPolicy {
    greedy_zsq(StateCoding::Tiles)
}

/// A greedy (not exploring) Zero-Sum Q(λ) policy over `state`.
fn greedy_zsq(state: StateCoding) -> FormationPolicy {
    let params = LearnParams {
        state,
        ..LearnParams::default()
    };
    let options = PolicyOptions {
        explore: false,
        ..PolicyOptions::default()
    };
    FormationPolicy::learning(G, Algorithm::ZeroSumQLambda, &params, options).unwrap()
}

#[test]
fn the_tile_coder_generalises_to_a_ball_in_the_next_cell_and_the_table_does_not() {
    // A helper becomes the attacker with the ball at x = 100 mm; then the same formation is
    // valued at x = 200 mm, in the next column of the grid (columns are 244 mm wide, one
    // boundary at 122 mm).
    let value_at = |p: &FormationPolicy, a: usize, x: f32| {
        let d = det([x, 0.0, 0.0, 0.0], &[]);
        let l = p.learner(LearnerRole::Helpers).unwrap();
        match l {
            AnyLearner::Table(Rule::Zsq(l)) => l.values().value(&encode_state(&G, &d), a, FAR_CELL),
            AnyLearner::Tiles(Rule::Zsq(l)) => {
                l.values().value(&encode(&G, &d).tiles[..], a, FAR_CELL)
            }
            _ => unreachable!(),
        }
    };
    for (mut p, shares) in [(zsq(true), false), (tiles_zsq(), true)] {
        assert_eq!(
            p.state_coding(),
            Some(p.learner(LearnerRole::Helpers).unwrap().state_coding())
        );
        let d = det([100.0, 0.0, 0.0, 0.0], &[]);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        let a = p.choice().formation as usize;
        p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
        let alpha = LearnParams::default().alpha;
        assert!((value_at(&p, a, 100.0) - alpha * 0.5).abs() < 1e-12);
        let there = value_at(&p, a, 200.0);
        if shares {
            assert!(there > 0.0 && there < alpha * 0.5, "{there}");
        } else {
            assert_eq!(there, 0.0);
        }
    }
}

/// Saves `p` as `policy` in a fresh folder, checks that the helpers' file names an
/// encoding starting with `encoding`, and deploys it with the table's defaults asked for
/// (the file decides): the folder, the helpers' file and the deployed policy.
fn saved_and_deployed(
    p: &FormationPolicy,
    name: &str,
    encoding: &str,
) -> (std::path::PathBuf, String, FormationPolicy) {
    let dir = std::env::temp_dir().join(format!("learned-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    p.save(&dir, "policy").unwrap();
    let text = std::fs::read_to_string(dir.join("policy.helpers.json")).unwrap();
    assert!(
        text.contains(&format!("\"encoding\":\"{encoding}")),
        "{:.200}",
        text
    );
    let q = FormationPolicy::from_saved(G, &dir, &LearnParams::default(), PolicyOptions::default())
        .unwrap();
    (dir, text, q)
}

#[test]
fn the_single_coding_values_an_action_the_same_wherever_the_ball_is_and_deploys_as_itself() {
    let mut p = greedy_zsq(StateCoding::Single);
    let value = |p: &FormationPolicy, a: usize| match p.learner(LearnerRole::Helpers).unwrap() {
        AnyLearner::Single(Rule::Zsq(l)) => l.values().value(&0, a, FAR_CELL),
        _ => unreachable!(),
    };
    // One step, a helper becoming the attacker with the ball at x = 100 mm, slow.
    let d = det([100.0, 0.0, 0.0, 0.0], &[]);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let a = p.choice().formation as usize;
    // The next step starts with the ball fast at the other end: the same (only) state.
    let far = det([-1000.0, -300.0, 900.0, 200.0], &[]);
    p.on_frame(&far, &play((0, 0)), &assignment(3, [1, 4], 2));
    let alpha = LearnParams::default().alpha;
    assert!(
        (value(&p, a) - alpha * 0.5).abs() < 1e-12,
        "{}",
        value(&p, a)
    );
    assert_eq!(
        p.learner(LearnerRole::Helpers).unwrap().weights().len(),
        3 * 17
    );

    let (dir, _, q) = saved_and_deployed(&p, "single", "hwang-single-v1");
    assert_eq!(q.state_coding(), Some(StateCoding::Single));
    for role in LearnerRole::ALL {
        assert_eq!(
            p.learner(role).unwrap().weights(),
            q.learner(role).unwrap().weights()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_tile_coded_policy_is_saved_and_deployed_with_its_coding_and_opponent_set() {
    let mut p = tiles_zsq();
    let d = det([100.0, 50.0, 400.0, 0.0], &[[150.0, 0.0]]);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    let (dir, text, q) = saved_and_deployed(&p, "tiles", "hwang-tiles-v1");
    assert!(text.contains("\"min_over\":\"observed\""));
    assert_eq!(q.state_coding(), Some(StateCoding::Tiles));
    for role in LearnerRole::ALL {
        let (mine, theirs) = (p.learner(role).unwrap(), q.learner(role).unwrap());
        assert_eq!(mine.weights(), theirs.weights());
        assert_eq!(theirs.min_over(), MinOver::Observed);
        assert_eq!(mine.coverage(), theirs.coverage());
    }
    // A table's defender file beside a tile coder's helpers file is refused, named.
    zsq(true).save(&dir, "table").unwrap();
    std::fs::copy(
        dir.join("table.defender.json"),
        dir.join("policy.defender.json"),
    )
    .unwrap();
    let err =
        FormationPolicy::from_saved(G, &dir, &LearnParams::default(), PolicyOptions::default())
            .unwrap_err();
    assert!(err.path.ends_with("policy.defender.json"), "{err}");
    assert!(
        matches!(err.error, learning::PolicyError::Encoding { .. }),
        "{err}"
    );
    // A policy of the plain min loads as one.
    let plain = LearnParams {
        min_over: MinOver::All,
        ..LearnParams::default()
    };
    FormationPolicy::learning(G, Algorithm::MinimaxQ, &plain, PolicyOptions::default())
        .unwrap()
        .save(&dir, "plain")
        .unwrap();
    let q = FormationPolicy::from_saved(
        G,
        &dir.join("plain"),
        &LearnParams::default(),
        PolicyOptions::default(),
    )
    .unwrap();
    assert_eq!(
        q.learner(LearnerRole::Defender).unwrap().min_over(),
        MinOver::All
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn coverage_counts_the_states_and_opponent_cells_learnt_from() {
    let mut p = zsq(true);
    let d = det([0.0, 0.0, 0.0, 0.0], &[[100.0, 0.0]]);
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
    p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
    let c = p.learner(LearnerRole::Helpers).unwrap().coverage();
    assert_eq!((c.rows, c.rows_visited), (N_STATES, 1));
    assert_eq!(c.entries, N_STATES * N_ACTIONS * N_OPPONENT_ACTIONS);
    assert_eq!(c.row_opponent_pairs_observed, 1);
    assert_eq!(c.visits_per_visited_row.max, 2);
    assert!(c.entries_visited >= 1 && c.entries_visited <= 2);
}
