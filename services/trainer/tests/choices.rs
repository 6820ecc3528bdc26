//! `soccer choices`: the same arguments give the same bytes whatever the number of workers;
//! the seeds are the held-out ones; the family is every choice against normal / middle.

use field_sim::opponents::OpponentKind;
use shared_types::{DefenderPosition, Formation};
use strategy::learned::Choice;
use trainer::choices::{choices_command, ChoicesArgs, EVALUATION_SEED_BASE};

fn args(workers: usize, out: &std::path::Path) -> ChoicesArgs {
    ChoicesArgs {
        opponents: vec![OpponentKind::Basic, OpponentKind::Wing],
        seeds: 2,
        first_seed: EVALUATION_SEED_BASE,
        choices: Vec::new(),
        policy: None,
        rounds: 1,
        round_minutes: 0.2,
        workers,
        out: out.to_path_buf(),
    }
}

fn read(out: &std::path::Path) -> (Vec<u8>, serde_json::Value) {
    let bytes = std::fs::read(out.join("choices.json")).unwrap();
    let json = serde_json::from_slice(&bytes).unwrap();
    (bytes, json)
}

/// A row's decisions summed over `kind` ("formations" or "defender_positions").
fn decisions(row: &serde_json::Value, kind: &str) -> u64 {
    let d = row["decisions"][kind].as_object().unwrap();
    assert_eq!(d.len(), 3, "{row}");
    d.values().map(|n| n.as_u64().unwrap()).sum()
}

fn run(workers: usize, out: &std::path::Path) -> (Vec<u8>, serde_json::Value) {
    let code = choices_command(args(workers, out));
    assert_eq!(code, 0);
    let bytes = std::fs::read(out.join("choices.json")).unwrap();
    let json = serde_json::from_slice(&bytes).unwrap();
    (bytes, json)
}

#[test]
fn the_same_seeds_give_the_same_bytes_with_any_number_of_workers() {
    let dir = tempfile::tempdir().unwrap();
    let (one, json) = run(1, &dir.path().join("one"));
    let (three, _) = run(3, &dir.path().join("three"));
    assert!(one == three, "choices.json differs between 1 and 3 workers");

    let seeds: Vec<u64> = json["evaluation_seeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert_eq!(seeds, [EVALUATION_SEED_BASE, EVALUATION_SEED_BASE + 1]);
    // 8 comparisons per opponent, two opponents.
    assert_eq!(json["family"]["m"], 16);
    let opponents = json["opponents"].as_array().unwrap();
    assert_eq!(opponents.len(), 2);
    for o in opponents {
        let rows = o["choices"].as_array().unwrap();
        assert_eq!(rows.len(), 9);
        let defaults: Vec<_> = rows.iter().filter(|r| r["vs_default"].is_null()).collect();
        assert_eq!(defaults.len(), 1, "only normal / middle has no comparison");
        assert_eq!(
            (
                defaults[0]["formation"].as_str(),
                defaults[0]["defender"].as_str()
            ),
            (Some("normal"), Some("middle"))
        );
        for r in rows {
            assert_eq!(r["per_seed"].as_array().unwrap().len(), 2, "{r}");
            // A fixed choice decides only its own formation and defender position.
            let total = decisions(r, "formations");
            assert!(total > 0, "{r}");
            let d = &r["decisions"];
            let (f, p) = (
                r["formation"].as_str().unwrap(),
                r["defender"].as_str().unwrap(),
            );
            assert_eq!(d["formations"][f].as_u64(), Some(total), "{r}");
            assert_eq!(d["defender_positions"][p].as_u64(), Some(total), "{r}");
        }
    }
    let md = std::fs::read_to_string(dir.path().join("one/choices.md")).unwrap();
    assert!(md.contains("## against `wing`"), "{md}");

    // A confirmatory run: two choices on later seeds. The family is only what was asked
    // for, and a choice's games are the full run's games of the same seed.
    let sub = dir.path().join("sub");
    let mut a = args(2, &sub);
    a.first_seed = EVALUATION_SEED_BASE + 1;
    a.choices = vec![Choice {
        formation: Formation::Defense,
        defender: DefenderPosition::Right,
    }];
    assert_eq!(choices_command(a), 0);
    let (_, part) = read(&sub);
    assert_eq!(part["family"]["m"], 2);
    assert_eq!(part["evaluation_seeds"][0], EVALUATION_SEED_BASE + 1);
    assert!(part["command"]
        .as_str()
        .unwrap()
        .ends_with("--first-seed 100002 --choices defense/right"));
    for (o, full) in part["opponents"].as_array().unwrap().iter().zip(opponents) {
        let rows = o["choices"].as_array().unwrap();
        assert_eq!(rows.len(), 2, "normal / middle and defense / right");
        // In table order: normal / middle is row 4 of 9, defense / right row 8.
        for (row, index) in rows.iter().zip([4, 8]) {
            let full_row = &full["choices"][index];
            assert_eq!(row["formation"], full_row["formation"]);
            assert_eq!(row["per_seed"][0], full_row["per_seed"][1], "seed 100002");
        }
    }
    // Seeds below the evaluation range are refused.
    let mut low = args(1, &dir.path().join("low"));
    low.first_seed = 7;
    assert_ne!(choices_command(low), 0);
}

/// `mirror` is our own team playing the other way: the fixed default against it is an even
/// game (it sees the truth exactly and at once, so it may be a little stronger), where a
/// mirror that got its wheels or its side wrong loses every game.
#[test]
fn the_mirror_team_plays_our_default_evenly() {
    use trainer::headless::{play_round, round_seed, OurTeam, RoundConfig};
    let (mut us, mut them) = (0, 0);
    for seed in 0..8 {
        let cfg = RoundConfig::new(
            OpponentKind::Mirror,
            2.0,
            round_seed(EVALUATION_SEED_BASE + seed, 0),
        );
        let mut policy = trainer::train::fixed_policy();
        let r = play_round(&cfg, OurTeam::Strategy(&mut policy), &mut |_| {}).unwrap();
        us += r.goals_for;
        them += r.goals_against;
    }
    println!("default against mirror, 8 x 2 min: {us} : {them}");
    assert!(us + them >= 4, "{us} : {them}: hardly a game");
    assert!(
        4 * us >= them && 4 * them >= us,
        "{us} : {them}: not an even game"
    );
}

/// A trained policy is played frozen and greedy beside normal / middle: one comparison per
/// opponent, the same bytes with any number of workers; a policy that cannot be read stops
/// the run before any game.
#[test]
fn a_saved_policy_is_compared_with_the_default_frozen() {
    use strategy::learned::{Algorithm, MinOver, StateCoding};
    let dir = tempfile::tempdir().unwrap();
    let trained = dir.path().join("trained");
    let code = trainer::train::train_command(trainer::train::TrainArgs {
        algo: Algorithm::ZeroSumQLambda,
        state: StateCoding::Table,
        min_over: MinOver::Observed,
        rewards: strategy::learned::Rewards::PAPER,
        alpha_decay: 1.0,
        alpha_schedule: strategy::learned::AlphaSchedule::Global,
        opponent: OpponentKind::RuleBased,
        rounds: 2,
        round_minutes: 0.5,
        seed: 3,
        out: trained.clone(),
    });
    assert_eq!(code, 0);
    let with_policy = |workers: usize, name: &str| {
        let out = dir.path().join(name);
        let mut a = args(workers, &out);
        a.opponents = vec![OpponentKind::RuleBased];
        a.policy = Some(trained.clone());
        assert_eq!(choices_command(a), 0);
        read(&out)
    };
    let (one, json) = with_policy(1, "p1");
    let (two, _) = with_policy(2, "p2");
    assert!(one == two, "choices.json differs between 1 and 2 workers");
    assert_eq!(json["family"]["m"], 1);
    let rows = json["opponents"][0]["choices"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["team"], "normal / middle");
    assert_eq!(rows[1]["team"], "policy (frozen, greedy)");
    assert_eq!(rows[1]["per_seed"].as_array().unwrap().len(), 2);
    // The policy row plays the policy: after two short rounds of training most states are
    // ties, drawn at random, so it takes more than normal / middle (a policy row that
    // silently played the fixed default would take nothing else).
    let d = &rows[1]["decisions"];
    let total = decisions(&rows[1], "formations");
    assert_eq!(decisions(&rows[1], "defender_positions"), total);
    assert!(
        d["formations"]["normal"].as_u64() < Some(total)
            && d["defender_positions"]["middle"].as_u64() < Some(total),
        "the policy decided only normal / middle: {d}"
    );
    assert!(json["command"].as_str().unwrap().contains("--policy"));

    let missing = dir.path().join("none");
    let mut a = args(1, &dir.path().join("bad"));
    a.policy = Some(missing);
    assert_ne!(choices_command(a), 0);
    assert!(!dir.path().join("bad/choices.json").exists());
}
