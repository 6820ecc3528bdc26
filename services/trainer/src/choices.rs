//! `soccer choices`: does the choice of formation matter at all? Before anything can learn
//! which formation and defender position to take, some choice must play better than
//! another. This plays each of the 9 fixed choices (3 helper formations × 3 defender
//! positions, never changing, nothing learnt) against each opponent on held-out seeds, and
//! compares each with the built-in default (normal / middle).
//!
//! * **Seeds**: evaluation seeds start at [`EVALUATION_SEED_BASE`], far from the seeds that
//!   training, the experiments and the tuning of the built-in teams use (1 … a few dozen).
//!   Seed `k` plays the world seeds `round_seed(k, r)` for every choice, so the choices of
//!   one seed meet the same kickoffs and referee draws: the comparisons are paired.
//! * **Sample**: a seed's goal difference per round (goals for − against, averaged over its
//!   rounds). The 95 % interval of a choice is Student's t over the seeds.
//! * **Family**: every choice played against normal / middle, for every opponent (8 ×
//!   opponents comparisons, or `--choices` × opponents), declared in `choices.json`. Each is a paired t-test over
//!   the seeds; p-values are Holm-adjusted over the whole family, and each difference gets
//!   a Bonferroni interval at confidence 1 − 0.05 / m.
//! * **Confirming**: a first run over all 9 is exploratory. To confirm what it suggested,
//!   play only those choices (`--choices`) on seeds no earlier run used (`--first-seed`):
//!   the family is then only what was declared, and the seeds are fresh.
//! * The output holds no wall-clock figure, so the same arguments give the same bytes,
//!   whatever the number of workers.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::Context as _;
use field_sim::opponents::OpponentKind;
use serde_json::json;
use shared_types::{DefenderPosition, Formation};
use strategy::learned::{Choice, FormationPolicy, LearnParams};

use crate::headless::VisionModel;
use crate::pool::run_parallel;
use crate::stats::{holm, mean_ci95, paired, Paired};
use crate::train::{frozen_options, pitch, play_rounds, ProgressBar, RunSpec};

/// The first evaluation seed.
pub const EVALUATION_SEED_BASE: u64 = 100_001;

/// The family-wise error rate of the comparisons.
pub const ALPHA: f64 = 0.05;

/// Arguments of `soccer choices`.
#[derive(Debug, Clone)]
pub struct ChoicesArgs {
    /// The opponents.
    pub opponents: Vec<OpponentKind>,
    /// Evaluation seeds (from `first_seed` on).
    pub seeds: u32,
    /// The first evaluation seed, at least [`EVALUATION_SEED_BASE`].
    pub first_seed: u64,
    /// The choices compared with normal / middle; empty: the other 8 (none when `policy`
    /// is given).
    pub choices: Vec<Choice>,
    /// A saved policy (`soccer train`'s DIR or DIR/policy), played frozen and greedily
    /// (ε = 0, learning off) and compared with normal / middle like a choice.
    pub policy: Option<PathBuf>,
    /// Rounds per seed and choice.
    pub rounds: u32,
    /// Match clock per round.
    pub round_minutes: f64,
    /// Worker threads.
    pub workers: usize,
    /// Output folder.
    pub out: PathBuf,
}

/// The 9 choices, in table order (formation major: attack, normal, defense; then left,
/// middle, right).
pub fn all_choices() -> [Choice; 9] {
    let f = [Formation::Attack, Formation::Normal, Formation::Defense];
    let d = [
        DefenderPosition::Left,
        DefenderPosition::Middle,
        DefenderPosition::Right,
    ];
    std::array::from_fn(|i| Choice {
        formation: f[i / 3],
        defender: d[i % 3],
    })
}

fn formation_name(f: Formation) -> &'static str {
    match f {
        Formation::Attack => "attack",
        Formation::Normal => "normal",
        Formation::Defense => "defense",
    }
}

fn defender_name(d: DefenderPosition) -> &'static str {
    match d {
        DefenderPosition::Left => "left",
        DefenderPosition::Middle => "middle",
        DefenderPosition::Right => "right",
    }
}

/// The decisions a cell's games took, summed over its seeds: a fixed choice takes only its
/// own; a policy shows what it chose.
fn decisions_json(p: &Played) -> serde_json::Value {
    let [attack, normal, defense] = p.formations;
    let [left, middle, right] = p.defender_positions;
    json!({
        "formations": { "attack": attack, "normal": normal, "defense": defense },
        "defender_positions": { "left": left, "middle": middle, "right": right },
    })
}

/// The 9 choices as `--choices` spells them, in [`all_choices`]'s order.
const CHOICE_ARG_NAMES: [&str; 9] = [
    "attack/left",
    "attack/middle",
    "attack/right",
    "normal/left",
    "normal/middle",
    "normal/right",
    "defense/left",
    "defense/middle",
    "defense/right",
];

/// Normal / middle's index in [`all_choices`].
pub const DEFAULT_INDEX: usize = 4;

/// `c`'s index in [`all_choices`].
pub fn choice_index(c: Choice) -> usize {
    all_choices()
        .iter()
        .position(|&x| x == c)
        .unwrap_or(DEFAULT_INDEX)
}

/// `normal/middle`, as `--choices` spells it.
pub fn choice_arg_name(c: Choice) -> &'static str {
    CHOICE_ARG_NAMES[choice_index(c)]
}

/// The choice [`choice_arg_name`] spells `name`.
pub fn choice_by_arg_name(name: &str) -> Option<Choice> {
    let i = CHOICE_ARG_NAMES.iter().position(|&n| n == name)?;
    Some(all_choices()[i])
}

/// `--choices`: one of the 9 by [`choice_arg_name`].
pub fn choice_arg() -> impl clap::builder::TypedValueParser<Value = Choice> {
    use clap::builder::{PossibleValuesParser, TypedValueParser as _};
    PossibleValuesParser::new(CHOICE_ARG_NAMES)
        .map(|name: String| choice_by_arg_name(&name).unwrap_or(Choice::DEFAULT))
}

/// A team of the comparison: a fixed choice, or the saved policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Entry {
    Fixed(Choice),
    Policy,
}

/// What `args` plays: normal / middle and the choices asked for (all 9 when none and no
/// policy), in table order, then the policy.
fn played(args: &ChoicesArgs) -> Vec<Entry> {
    let all = args.choices.is_empty() && args.policy.is_none();
    let mut out: Vec<Entry> = all_choices()
        .into_iter()
        .filter(|&c| c == Choice::DEFAULT || all || args.choices.contains(&c))
        .map(Entry::Fixed)
        .collect();
    if args.policy.is_some() {
        out.push(Entry::Policy);
    }
    out
}

fn entry_name(e: Entry) -> String {
    match e {
        Entry::Fixed(c) => choice_name(c),
        Entry::Policy => "policy (frozen, greedy)".to_string(),
    }
}

/// The saved policy of `args`, frozen and greedy, its tie-breaking draws seeded by `seed`.
fn frozen_policy(path: &std::path::Path, seed: u64) -> anyhow::Result<FormationPolicy> {
    // The file error's own text names the file and its cause; its source chain would
    // repeat the cause.
    FormationPolicy::from_saved(pitch(), path, &LearnParams::default(), frozen_options(seed))
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// `normal / middle`.
pub fn choice_name(c: Choice) -> String {
    format!(
        "{} / {}",
        formation_name(c.formation),
        defender_name(c.defender)
    )
}

#[derive(Debug, Clone, Copy)]
struct Job {
    opponent: usize,
    choice: usize,
    seed: u64,
}

/// Goals for and against over a job's rounds.
type Goals = (u32, u32);

/// What a job's rounds gave: the goals, and what the team chose at its decisions.
#[derive(Debug, Clone, Copy, Default)]
struct Played {
    goals: Goals,
    /// Decisions per formation (attack, normal, defense).
    formations: [u64; 3],
    /// Decisions per defender position (left, middle, right).
    defender_positions: [u64; 3],
}

/// `soccer choices`; returns the exit code.
pub fn choices_command(args: ChoicesArgs) -> i32 {
    match run(&args) {
        Ok(()) => 0,
        Err(e) if crate::interrupt::is_interrupted(&e) => {
            log::warn!(
                "soccer choices: interrupted; nothing was written (choices does not resume)"
            );
            crate::interrupt::EXIT_CODE
        }
        Err(e) => {
            log::error!("soccer choices: {e:#}");
            1
        }
    }
}

fn run(args: &ChoicesArgs) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    anyhow::ensure!(
        args.first_seed >= EVALUATION_SEED_BASE,
        "--first-seed {}: evaluation seeds start at {EVALUATION_SEED_BASE} (the seeds below are \
         training's, the experiments' and the tuning's)",
        args.first_seed
    );
    let seeds: Vec<u64> = (0..args.seeds as u64)
        .map(|k| args.first_seed + k)
        .collect();
    let choices = played(args);
    anyhow::ensure!(
        choices.len() >= 2,
        "--choices: name at least one choice other than normal/middle"
    );
    if let Some(path) = &args.policy {
        // Refused here, once, with the file named, before any game.
        frozen_policy(path, 0)?;
    }
    let mut jobs = Vec::new();
    for o in 0..args.opponents.len() {
        for c in 0..choices.len() {
            for &seed in &seeds {
                jobs.push(Job {
                    opponent: o,
                    choice: c,
                    seed,
                });
            }
        }
    }
    let round_ns = (args.round_minutes * 60e9) as u64;
    let mut bar = ProgressBar::new("choices", jobs.len() as u64 * args.rounds as u64 * round_ns);
    let played = run_jobs(args, &jobs, &choices, &mut bar)?;
    bar.finish(jobs.len() as u64 * args.rounds as u64 * round_ns, "done");

    let report = Report::new(args, &seeds, &choices, &jobs, &played);
    let json = serde_json::to_string_pretty(&report.json(args, &seeds))? + "\n";
    runtime::report::write_atomic(&args.out.join("choices.json"), json.as_bytes())?;
    let md = report.markdown(args);
    runtime::report::write_atomic(&args.out.join("choices.md"), md.as_bytes())?;
    println!("{md}");
    Ok(())
}

/// Plays every job on `args.workers` threads; results in job order.
fn run_jobs(
    args: &ChoicesArgs,
    jobs: &[Job],
    choices: &[Entry],
    bar: &mut ProgressBar,
) -> anyhow::Result<Vec<Played>> {
    let done_ns = AtomicU64::new(0);
    // A redraw on a terminal; otherwise a line at every 5 % of the games.
    let mut reported = 0;
    run_parallel(
        jobs.len(),
        args.workers,
        |i| play(args, &jobs[i], choices[jobs[i].choice], &done_ns),
        |n| {
            // Not once interrupted: the games that stop then count as finished.
            if crate::interrupt::check().is_err() {
                return;
            }
            let step = n * 20 / jobs.len().max(1);
            if bar.due() || step > reported {
                reported = step;
                let status = format!("{n}/{} games", jobs.len());
                bar.round_done(done_ns.load(Ordering::Relaxed), &status);
            }
        },
    )
}

fn play(
    args: &ChoicesArgs,
    job: &Job,
    entry: Entry,
    done_ns: &AtomicU64,
) -> anyhow::Result<Played> {
    let mut policy = match (entry, &args.policy) {
        (Entry::Fixed(choice), _) => FormationPolicy::fixed(pitch(), choice),
        (Entry::Policy, Some(path)) => frozen_policy(path, job.seed)?,
        (Entry::Policy, None) => anyhow::bail!("no policy to play"),
    };
    let spec = RunSpec {
        opponent: args.opponents[job.opponent],
        rounds: args.rounds,
        round_minutes: args.round_minutes,
        seed: job.seed,
        vision: VisionModel::MEASURED,
    };
    let mut last = 0u64;
    let mut progress = |t: u64| {
        done_ns.fetch_add(t.saturating_sub(last), Ordering::Relaxed);
        last = last.max(t);
    };
    let out = play_rounds(&spec, &mut policy, &mut |_, _| {}, &mut progress)?;
    let goals = out
        .rounds
        .iter()
        .fold((0, 0), |(f, a), r| (f + r.goals_for, a + r.goals_against));
    let stats = policy.stats();
    Ok(Played {
        goals,
        formations: stats.formations,
        defender_positions: stats.defender_positions,
    })
}

/// One choice against one opponent.
struct Cell {
    /// Goal difference per round, per seed.
    diff: Vec<f64>,
    /// Summed over the seeds.
    played: Played,
    /// Against normal / middle (None for normal / middle itself).
    vs_default: Option<Paired>,
    p_holm: f64,
}

struct Report {
    /// [opponent][choice]
    cells: Vec<Vec<Cell>>,
    choices: Vec<Entry>,
    family: usize,
}

impl Report {
    fn new(
        args: &ChoicesArgs,
        seeds: &[u64],
        choices: &[Entry],
        jobs: &[Job],
        played: &[Played],
    ) -> Report {
        let per_round = |g: Goals| (g.0 as f64 - g.1 as f64) / args.rounds.max(1) as f64;
        let default = choices
            .iter()
            .position(|&c| c == Entry::Fixed(Choice::DEFAULT))
            .expect("normal / middle is always played");
        let family = args.opponents.len() * (choices.len() - 1);
        let bonferroni = ALPHA / family.max(1) as f64;
        let mut cells: Vec<Vec<Cell>> = (0..args.opponents.len())
            .map(|_| {
                (0..choices.len())
                    .map(|_| Cell {
                        diff: Vec::with_capacity(seeds.len()),
                        played: Played::default(),
                        vs_default: None,
                        p_holm: f64::NAN,
                    })
                    .collect()
            })
            .collect();
        for (job, p) in jobs.iter().zip(played) {
            let cell = &mut cells[job.opponent][job.choice];
            cell.diff.push(per_round(p.goals));
            let sum = &mut cell.played;
            sum.goals.0 += p.goals.0;
            sum.goals.1 += p.goals.1;
            for k in 0..3 {
                sum.formations[k] += p.formations[k];
                sum.defender_positions[k] += p.defender_positions[k];
            }
        }
        let mut ps = Vec::new();
        for row in cells.iter_mut() {
            let base = row[default].diff.clone();
            for (c, cell) in row.iter_mut().enumerate() {
                if c == default {
                    continue;
                }
                let d: Vec<f64> = cell.diff.iter().zip(&base).map(|(a, b)| a - b).collect();
                let p = paired(&d, bonferroni);
                ps.push(p.p);
                cell.vs_default = Some(p);
            }
        }
        let adjusted = holm(&ps);
        let mut k = 0;
        for row in cells.iter_mut() {
            for cell in row.iter_mut().filter(|c| c.vs_default.is_some()) {
                cell.p_holm = adjusted[k];
                k += 1;
            }
        }
        Report {
            cells,
            choices: choices.to_vec(),
            family,
        }
    }

    /// The choice with the highest mean goal difference.
    fn best(&self, opponent: usize) -> usize {
        let mean = |c: &Cell| mean_ci95(&c.diff).0;
        (0..self.choices.len())
            .max_by(|&a, &b| {
                mean(&self.cells[opponent][a]).total_cmp(&mean(&self.cells[opponent][b]))
            })
            .unwrap_or(0)
    }

    fn json(&self, args: &ChoicesArgs, seeds: &[u64]) -> serde_json::Value {
        let opponents: Vec<serde_json::Value> = args
            .opponents
            .iter()
            .enumerate()
            .map(|(o, kind)| {
                let rows: Vec<serde_json::Value> = self.cells[o]
                    .iter()
                    .zip(&self.choices)
                    .map(|(cell, entry)| {
                        let (mean, half) = mean_ci95(&cell.diff);
                        let (formation, defender) = match entry {
                            Entry::Fixed(c) => (formation_name(c.formation), defender_name(c.defender)),
                            Entry::Policy => ("policy", "policy"),
                        };
                        json!({
                            "team": entry_name(*entry),
                            "formation": formation,
                            "defender": defender,
                            "goal_diff_per_round": mean,
                            "ci95": [mean - half, mean + half],
                            "goals_for": cell.played.goals.0,
                            "goals_against": cell.played.goals.1,
                            "decisions": decisions_json(&cell.played),
                            "per_seed": cell.diff,
                            "vs_default": cell.vs_default.map(|p| json!({
                                "mean": p.mean,
                                "p": p.p,
                                "p_holm": cell.p_holm,
                                "bonferroni_interval": [p.low, p.high],
                            })),
                        })
                    })
                    .collect();
                let best = self.best(o);
                let b = &self.cells[o][best];
                json!({
                    "opponent": kind.name(),
                    "choices": rows,
                    "best": entry_name(self.choices[best]),
                    "best_beats_default": b.vs_default.is_some_and(|p| p.low > 0.0) && b.p_holm < ALPHA,
                })
            })
            .collect();
        json!({
            "command": command_line(args),
            "evaluation_seeds": seeds,
            "rounds_per_seed": args.rounds,
            "round_minutes": args.round_minutes,
            "sample": "a seed's goal difference per round (goals for - against)",
            "family": {
                "comparisons": format!(
                    "each of the {} other choices against normal / middle, per opponent: paired t-tests over the seeds",
                    self.choices.len() - 1
                ),
                "m": self.family,
                "alpha": ALPHA,
                "p_adjustment": "holm",
                "intervals": format!("Bonferroni: confidence 1 - {ALPHA} / {}", self.family),
            },
            "opponents": opponents,
        })
    }

    fn markdown(&self, args: &ChoicesArgs) -> String {
        let mut md = format!(
            "# Does the choice matter? {} seeds × {} round(s) of {} min per choice\n\n\
             `{}`\n\n\
             Goal difference per round (goals for − against), mean over the held-out seeds \
             with its 95 % interval; against normal / middle: Holm-adjusted p over the family \
             of {} comparisons, and the Bonferroni interval (confidence 1 − {ALPHA} / {}).\n",
            args.seeds,
            args.rounds,
            args.round_minutes,
            command_line(args),
            self.family,
            self.family
        );
        for (o, kind) in args.opponents.iter().enumerate() {
            md += &format!("\n## against `{}`\n\n", kind.name());
            if self.choices.len() == 9 && !self.choices.contains(&Entry::Policy) {
                md += &self.grid(o);
            } else {
                md += &self.list(o);
            }
            let best = self.best(o);
            let b = &self.cells[o][best];
            md += &format!("\nbest: **{}**", entry_name(self.choices[best]));
            match b.vs_default {
                Some(p) => {
                    md += &format!(
                        ", {:+.2} goals per round over normal / middle, Bonferroni interval [{:+.2}, {:+.2}], Holm p = {}{}\n",
                        p.mean, p.low, p.high, p_text(b.p_holm),
                        if p.low > 0.0 && b.p_holm < ALPHA { ": it beats the default" } else { ": not distinguishable from the default" }
                    );
                }
                None => md += ": the default itself\n",
            }
        }
        md
    }

    /// The 9 choices of opponent `o` as a formation × defender table.
    fn grid(&self, o: usize) -> String {
        let mut md = String::from(
            "| formation \\ defender | left | middle | right |\n|---|---:|---:|---:|\n",
        );
        for (f, name) in ["attack", "normal", "defense"].into_iter().enumerate() {
            let cells: Vec<String> = (0..3)
                .map(|d| {
                    let (m, h) = mean_ci95(&self.cells[o][3 * f + d].diff);
                    format!("{m:+.2} ± {h:.2}")
                })
                .collect();
            md += &format!("| {name} | {} |\n", cells.join(" | "));
        }
        md
    }

    /// The choices of opponent `o`, a line each, with their comparison.
    fn list(&self, o: usize) -> String {
        let mut md = String::from(
            "| choice | goal difference per round | − normal / middle | Bonferroni interval | Holm p |\n\
             |---|---:|---:|---|---:|\n",
        );
        for (cell, &entry) in self.cells[o].iter().zip(&self.choices) {
            let (m, h) = mean_ci95(&cell.diff);
            let vs = match cell.vs_default {
                Some(p) => format!(
                    "{:+.2} | [{:+.2}, {:+.2}] | {}",
                    p.mean,
                    p.low,
                    p.high,
                    p_text(cell.p_holm)
                ),
                None => "– | – | –".to_string(),
            };
            md += &format!("| {} | {m:+.2} ± {h:.2} | {vs} |\n", entry_name(entry));
        }
        md
    }
}

/// A p-value for the tables: three decimals, four below 0.001, or a bound when tiny.
pub(crate) fn p_text(p: f64) -> String {
    if p < 1e-4 {
        "< 0.0001".to_string()
    } else if p < 1e-3 {
        format!("{p:.4}")
    } else {
        format!("{p:.3}")
    }
}

/// The command that reproduces `args`'s output.
fn command_line(args: &ChoicesArgs) -> String {
    let mut line = format!(
        "soccer choices --opponents {} --seeds {} --rounds {} --round-minutes {}",
        args.opponents
            .iter()
            .map(|o| o.name())
            .collect::<Vec<_>>()
            .join(","),
        args.seeds,
        args.rounds,
        args.round_minutes
    );
    if args.first_seed != EVALUATION_SEED_BASE {
        line += &format!(" --first-seed {}", args.first_seed);
    }
    if let Some(path) = &args.policy {
        line += &format!(" --policy {}", path.display());
    }
    if !args.choices.is_empty() {
        let names: Vec<&str> = args.choices.iter().map(|&c| choice_arg_name(c)).collect();
        line += &format!(" --choices {}", names.join(","));
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_choice_is_spelt_by_its_formation_and_defender() {
        for c in all_choices() {
            let want = format!(
                "{}/{}",
                formation_name(c.formation),
                defender_name(c.defender)
            );
            assert_eq!(choice_arg_name(c), want);
        }
    }

    #[test]
    fn a_tiny_p_value_is_printed_as_a_bound() {
        assert_eq!(p_text(1.8e-5), "< 0.0001");
        assert_eq!(p_text(0.0), "< 0.0001");
        assert_eq!(p_text(1e-4), "0.0001");
        assert_eq!(p_text(0.00047), "0.0005");
        assert_eq!(p_text(0.0412), "0.041");
        assert_eq!(p_text(1.0), "1.000");
    }
}
