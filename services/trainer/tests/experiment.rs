//! `soccer experiment`: the plan's seeds and family are declared; the same plan gives the
//! same `experiment.json` bytes whatever the number of workers and however often the run
//! was stopped and resumed (only unfinished jobs are played again; a corrupt job file is
//! replaced, a plan of other arguments refused); and it plays exactly the games that
//! `soccer train` and `soccer choices` play.

use std::path::Path;

use field_sim::opponents::OpponentKind;
use strategy::learned::{Algorithm, AlphaSchedule, MinOver, StateCoding};
use trainer::experiment::{experiment, ExperimentArgs, DEFENSE_LEFT, FIRST_EVAL_SEED};

fn tiny(out: &Path, workers: usize) -> ExperimentArgs {
    ExperimentArgs {
        rounds: 2,
        seeds: 2,
        round_minutes: 0.1,
        opponents: vec![OpponentKind::RuleBased],
        eval_every: 1,
        eval_seeds: 2,
        first_eval_seed: FIRST_EVAL_SEED,
        eval_rounds: 1,
        best_fixed: vec![(OpponentKind::RuleBased, DEFENSE_LEFT)],
        state: StateCoding::Table,
        min_over: MinOver::Observed,
        rewards: strategy::learned::Rewards::PAPER,
        alpha_decay: 1.0,
        alpha_schedule: AlphaSchedule::Global,
        workers,
        out: out.to_path_buf(),
    }
}

/// 3 learners × 2 training seeds, 9 fixed choices, rule-based vs basic.
const JOBS: usize = 16;

fn report(out: &Path) -> (Vec<u8>, serde_json::Value) {
    let bytes = std::fs::read(out.join("experiment.json")).unwrap();
    let json = serde_json::from_slice(&bytes).unwrap();
    (bytes, json)
}

fn u64s(v: &serde_json::Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

#[test]
fn the_same_plan_gives_the_same_bytes_whatever_the_workers_and_the_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("one");
    let c = experiment(&tiny(&one, 1)).unwrap();
    assert_eq!((c.played, c.reused, c.replaced), (JOBS, 0, 0));
    let (bytes, json) = report(&one);
    let three = dir.path().join("three");
    experiment(&tiny(&three, 3)).unwrap();
    assert!(
        report(&three).0 == bytes,
        "experiment.json differs between 1 and 3 workers"
    );

    let plan = &json["plan"];
    assert_eq!(u64s(&plan["training_seeds"]), [1, 2]);
    assert_eq!(
        u64s(&plan["evaluation_seeds"]),
        [FIRST_EVAL_SEED, FIRST_EVAL_SEED + 1]
    );
    assert_eq!(u64s(&plan["checkpoints"]), [0, 1, 2]);
    // Per opponent: 3 learners and the declared best against the default, Table 2, Zero-Sum
    // Q(λ) against the other two; then rule-based against basic.
    assert_eq!(plan["m"], 8);
    let comparisons = json["results"]["comparisons"].as_array().unwrap();
    assert_eq!(comparisons.len(), 8);
    assert_eq!(plan["family"].as_array().unwrap().len(), 8);
    for (c, name) in comparisons.iter().zip(plan["family"].as_array().unwrap()) {
        assert_eq!(&c["comparison"], name);
        assert!(
            c["p_holm"].as_f64().unwrap() >= c["p"].as_f64().unwrap(),
            "{c}"
        );
    }
    let text = String::from_utf8_lossy(&bytes);
    assert!(!text.contains("wall"), "experiment.json holds a wall time");
    let o = &json["results"]["opponents"][0];
    assert_eq!(o["fixed"].as_array().unwrap().len(), 9);
    assert_eq!(o["learners"].as_array().unwrap().len(), 3);
    for l in o["learners"].as_array().unwrap() {
        let evals = l["evaluations"].as_array().unwrap();
        assert_eq!(evals.len(), 3, "{l}");
        assert_eq!(evals[0]["per_training_seed"].as_array().unwrap().len(), 2);
    }
    for name in [
        "curves-rule-based.svg",
        "regret-rule-based.svg",
        "choices-rule-based.svg",
    ] {
        assert!(one.join(name).exists(), "{name}");
    }
    assert!(std::fs::read_to_string(one.join("report.md"))
        .unwrap()
        .contains("## The family"));

    // Stopped after some jobs: only the others are played again, and the bytes are the same.
    let jobs: Vec<_> = std::fs::read_dir(one.join("jobs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(jobs.len(), JOBS);
    for p in jobs.iter().step_by(3) {
        std::fs::remove_file(p).unwrap();
    }
    let c = experiment(&tiny(&one, 2)).unwrap();
    assert_eq!((c.played, c.reused, c.replaced), (6, JOBS - 6, 0));
    assert!(
        report(&one).0 == bytes,
        "experiment.json differs after a resume"
    );

    // A corrupt job file is counted, played again, and changes nothing.
    std::fs::write(&jobs[1], b"{\"spec\": tru").unwrap();
    let c = experiment(&tiny(&one, 2)).unwrap();
    assert_eq!((c.played, c.reused, c.replaced), (1, JOBS - 1, 1));
    assert!(report(&one).0 == bytes);

    // Other arguments on the same folder are refused, the reason named; nothing is lost.
    let mut other = tiny(&one, 1);
    other.rounds = 3;
    let e = experiment(&other).unwrap_err().to_string();
    assert!(
        e.contains("experiment.json") && e.contains("planned with other arguments"),
        "{e}"
    );
    assert!(report(&one).0 == bytes);
}

/// A learner's training is `soccer train`'s, its last evaluation is `soccer choices
/// --policy` on the policy it saved, and a fixed choice's games are `soccer choices`'s.
#[test]
fn it_plays_the_games_train_and_choices_play() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    experiment(&tiny(&out, 2)).unwrap();
    let (_, json) = report(&out);
    let zsq = &json["results"]["opponents"][0]["learners"][0];
    assert_eq!(zsq["learner"], "zsq");

    let train_dir = dir.path().join("train");
    let code = trainer::train::train_command(trainer::train::TrainArgs {
        algo: Algorithm::ZeroSumQLambda,
        state: StateCoding::Table,
        min_over: MinOver::Observed,
        rewards: strategy::learned::Rewards::PAPER,
        alpha_decay: 1.0,
        alpha_schedule: AlphaSchedule::Global,
        opponent: OpponentKind::RuleBased,
        rounds: 2,
        round_minutes: 0.1,
        seed: 1,
        out: train_dir.clone(),
    });
    assert_eq!(code, 0);
    // scores.csv: round,goals_for,goals_against,...
    let csv = std::fs::read_to_string(train_dir.join("scores.csv")).unwrap();
    let job: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("jobs/learn-zsq-rule-based-seed1.json")).unwrap(),
    )
    .unwrap();
    let training = job["result"]["training"].as_array().unwrap();
    for (line, t) in csv.lines().skip(1).zip(training) {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(
            cols[1].parse::<u64>().unwrap(),
            t[0].as_u64().unwrap(),
            "{line}"
        );
        assert_eq!(
            cols[2].parse::<u64>().unwrap(),
            t[1].as_u64().unwrap(),
            "{line}"
        );
    }
    assert_eq!(csv.lines().count() - 1, training.len());

    let choices_dir = dir.path().join("choices");
    let code = trainer::choices::choices_command(trainer::choices::ChoicesArgs {
        opponents: vec![OpponentKind::RuleBased],
        seeds: 2,
        first_seed: FIRST_EVAL_SEED,
        choices: Vec::new(),
        policy: Some(out.join("policies/zsq-rule-based-seed1")),
        rounds: 1,
        round_minutes: 0.1,
        workers: 1,
        out: choices_dir.clone(),
    });
    assert_eq!(code, 0);
    let ch: serde_json::Value =
        serde_json::from_slice(&std::fs::read(choices_dir.join("choices.json")).unwrap()).unwrap();
    let rows = &ch["opponents"][0]["choices"];
    let last = job["result"]["eval"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .clone();
    assert_eq!(
        rows[1]["per_seed"], last,
        "the last evaluation is not choices --policy's"
    );
    let default = &json["results"]["opponents"][0]["fixed"][4];
    assert_eq!(default["choice"], "normal/middle");
    assert_eq!(rows[0]["per_seed"], default["per_eval_seed"]);
}

const TRAINER: &str = env!("CARGO_BIN_EXE_soccer-trainer");

fn saved_jobs(out: &Path) -> usize {
    std::fs::read_dir(out.join("jobs"))
        .map(|d| {
            d.filter(|e| {
                e.as_ref()
                    .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "json"))
            })
            .count()
        })
        .unwrap_or(0)
}

/// Ctrl-C in the middle, then the same command: the jobs saved before the stop are taken,
/// the rest played, and experiment.json is the bytes of a run never stopped.
#[test]
fn after_ctrl_c_the_same_command_resumes() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = [
        "experiment",
        "--rounds",
        "2",
        "--seeds",
        "2",
        "--round-minutes",
        "0.3",
        "--opponents",
        "rule-based",
        "--eval-every",
        "1",
        "--eval-seeds",
        "2",
        "--workers",
        "1",
        "--out",
    ];
    let mut cmd = Command::new(TRAINER);
    // SIGINT not ignored in the child, even if this test was started with it ignored (a
    // background job of a shell without job control inherits it so, and the trainer keeps
    // an ignored SIGINT ignored).
    // SAFETY: signal(2) is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut cmd, || {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    let mut child = cmd
        .args(args)
        .arg(&out)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while saved_jobs(&out) < 2 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "it finished before it could be stopped"
        );
        assert!(t0.elapsed().as_secs() < 300, "no job finished in 300 s");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    // SAFETY: kill(2) on the child's pid, which has not been reaped (no wait yet).
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let stopped = child.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(
        stopped.status.code(),
        Some(130),
        "not stopped by Ctrl-C: {said}"
    );
    let saved = saved_jobs(&out);
    assert!((2..JOBS).contains(&saved), "{saved} jobs saved");
    assert!(
        said.contains(&format!(
            "interrupted; {saved} of {JOBS} jobs are saved in {}, and the same command resumes",
            out.join("jobs").display()
        )),
        "{said}"
    );

    let o = Command::new(TRAINER).args(args).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains(&format!(
            "{} jobs played, {saved} taken from an earlier run",
            JOBS - saved
        )),
        "{said}"
    );

    let whole = dir.path().join("whole");
    let mut a = tiny(&whole, 2);
    a.round_minutes = 0.3;
    experiment(&a).unwrap();
    assert!(
        report(&out).0 == report(&whole).0,
        "a resumed run's experiment.json differs"
    );
}

/// Rounds long enough for weights to be updated more than once.
const VISITS_ROUND_MINUTES: f64 = 2.0;

/// `--rewards goals`, `--alpha-decay` and `--alpha-schedule` are part of the plan (and the command), so a folder
/// of one is never resumed with another; the defaults are not named, as before the flags;
/// and `soccer train` with the same flags learns the same policies.
#[test]
fn the_reward_set_and_the_step_size_decay_are_part_of_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    // Plays `args`, checks that its plan and command name `key` = `value` as `flag`, and
    // that the folder is not resumed with the defaults.
    let planned = |args: ExperimentArgs, key: &str, value: serde_json::Value, flag: &str| {
        let out = args.out.clone();
        experiment(&args).unwrap();
        let (_, json) = report(&out);
        assert_eq!(json["plan"][key], value);
        let command = json["plan"]["command"].as_str().unwrap();
        assert!(command.contains(flag), "{command}");
        let e = experiment(&tiny(&out, 2)).unwrap_err().to_string();
        assert!(e.contains("planned with other arguments"), "{e}");
        out
    };
    let mut goals = tiny(&dir.path().join("goals"), 2);
    goals.rewards = strategy::learned::Rewards::GOALS;
    let goals = planned(goals, "rewards", "goals".into(), "--rewards goals");
    let paper = dir.path().join("paper");
    experiment(&tiny(&paper, 2)).unwrap();
    let plan = &report(&paper).1["plan"];
    for key in ["rewards", "alpha_decay", "alpha_schedule"] {
        assert!(plan.get(key).is_none(), "{key} named with its default");
    }

    // A falling step size reaches the learners: their policies differ.
    let mut decay = tiny(&dir.path().join("decay"), 2);
    decay.alpha_decay = 0.5;
    let decay = planned(decay, "alpha_decay", 0.5.into(), "--alpha-decay 0.5");
    let policy =
        |dir: &Path| std::fs::read(dir.join("policies/zsq-rule-based-seed1.helpers.json")).unwrap();
    assert_ne!(policy(&decay), policy(&paper));
    // Each weight's own step size is planned as well. (Its first update is the global
    // rule's, so it shows only in longer rounds: below.)
    let mut visits = tiny(&dir.path().join("visits"), 2);
    visits.alpha_schedule = AlphaSchedule::Visits;
    visits.round_minutes = VISITS_ROUND_MINUTES;
    let visits = planned(
        visits,
        "alpha_schedule",
        "visits".into(),
        "--alpha-schedule visits",
    );

    // `soccer train` with the same flags learns the same policies.
    let trained = |rewards, alpha_decay, alpha_schedule, round_minutes, name: &str| {
        let out = dir.path().join(name);
        let code = trainer::train::train_command(trainer::train::TrainArgs {
            algo: Algorithm::ZeroSumQLambda,
            state: StateCoding::Table,
            min_over: MinOver::Observed,
            rewards,
            alpha_decay,
            alpha_schedule,
            opponent: OpponentKind::RuleBased,
            rounds: 2,
            round_minutes,
            seed: 1,
            out: out.clone(),
        });
        assert_eq!(code, 0);
        std::fs::read(out.join("policy.helpers.json")).unwrap()
    };
    let paper_rewards = strategy::learned::Rewards::PAPER;
    let global = AlphaSchedule::Global;
    assert_eq!(
        trained(paper_rewards, 0.5, global, 0.1, "train-decay"),
        policy(&decay)
    );
    let goal_rewards = strategy::learned::Rewards::GOALS;
    assert_eq!(
        trained(goal_rewards, 1.0, global, 0.1, "train-goals"),
        policy(&goals)
    );
    let (visits_schedule, minutes) = (AlphaSchedule::Visits, VISITS_ROUND_MINUTES);
    let by_visits = trained(paper_rewards, 1.0, visits_schedule, minutes, "train-visits");
    assert!(
        by_visits == policy(&visits),
        "soccer train learnt another policy by visits"
    );
    let by_one_alpha = trained(paper_rewards, 1.0, global, minutes, "train-global");
    assert!(
        by_one_alpha != by_visits,
        "each weight's own α did not reach the learners"
    );
}
