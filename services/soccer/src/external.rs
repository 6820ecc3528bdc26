//! `soccer train` and `soccer experiment` belong to the trainer crate (`services/trainer`):
//! `soccer` runs its binary, [`TRAINER_BIN`] in the folder of the `soccer` executable, the
//! way cargo and git run their subcommands, so the launcher never links the simulator.
//!
//! Every argument after the subcommand is passed through untouched (the trainer parses
//! them, so its help and its errors are the user's), stdio is inherited, and the exit code
//! is the trainer's: on Unix the trainer replaces this process (`exec`, as cargo does), so
//! a signal that ends it ends `soccer train` too. A missing binary is one line saying to
//! build the whole workspace, exit 2.

use std::ffi::{OsStr, OsString};
use std::path::PathBuf;

/// The trainer's binary, beside `soccer`.
pub const TRAINER_BIN: &str = "soccer-trainer";

/// The subcommands the trainer runs.
pub const TRAINER_SUBCOMMANDS: [&str; 3] = ["train", "choices", "experiment"];

/// The exit code when the trainer cannot be run (missing, not executable).
pub const EXIT_NO_TRAINER: i32 = 2;

/// If `argv` (the arguments without the program name) is one of the trainer's subcommands,
/// that subcommand and its arguments: `train …` and `experiment …` as they are, and
/// `help train` / `help experiment` as `--help` of that subcommand.
pub fn trainer_command(argv: &[OsString]) -> Option<(&'static str, Vec<OsString>)> {
    let sub = |a: &OsStr| TRAINER_SUBCOMMANDS.into_iter().find(|s| a == *s);
    match argv {
        [first, rest @ ..] => {
            if let Some(s) = sub(first) {
                return Some((s, rest.to_vec()));
            }
            match rest {
                [name, ..] if first == "help" => sub(name).map(|s| (s, vec!["--help".into()])),
                _ => None,
            }
        }
        [] => None,
    }
}

/// The trainer's binary: [`TRAINER_BIN`] in the folder of the running executable.
pub fn trainer_path() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(TRAINER_BIN)))
        .unwrap_or_else(|| PathBuf::from(TRAINER_BIN))
}

/// Runs `soccer-trainer <sub> <args…>` in place of this process. Returns only if it could
/// not be started: the message is printed and the exit code is [`EXIT_NO_TRAINER`].
pub fn run_trainer(sub: &str, args: &[OsString]) -> i32 {
    use std::os::unix::process::CommandExt as _;
    let path = trainer_path();
    let e = std::process::Command::new(&path).arg(sub).args(args).exec();
    if e.kind() == std::io::ErrorKind::NotFound {
        log::error!(
            "{} is missing: build the whole workspace (cargo build --release --workspace --bins)",
            path.display()
        );
    } else {
        log::error!("cannot run {}: {e}", path.display());
    }
    EXIT_NO_TRAINER
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(v: &[&str]) -> Vec<OsString> {
        v.iter().map(OsString::from).collect()
    }

    #[test]
    fn the_trainers_subcommands_take_every_argument_untouched() {
        let a = args(&["train", "--algo", "zsq", "--", "-x", "--help"]);
        assert_eq!(
            trainer_command(&a),
            Some(("train", args(&["--algo", "zsq", "--", "-x", "--help"])))
        );
        assert_eq!(
            trainer_command(&args(&["experiment"])),
            Some(("experiment", vec![]))
        );
        assert_eq!(
            trainer_command(&args(&["help", "experiment"])),
            Some(("experiment", args(&["--help"])))
        );
    }

    #[test]
    fn the_launchers_own_commands_stay_with_the_launcher() {
        for a in [
            &["run", "train"][..],
            &["help"],
            &["help", "run"],
            &["--help"],
            &[],
            &["trainer"],
            &["--", "train"],
        ] {
            assert_eq!(trainer_command(&args(a)), None, "{a:?}");
        }
    }
}
