//! The real-time profile `config/stack-rt.toml`: SCHED_FIFO for exactly the loops that keep
//! time (the physics loop, control, each transmitter), pinned to their core, and every
//! other thread (renderer, firmware, latency writers, vision, strategy) under the normal
//! scheduler where the profile puts it. Read off the live stack's threads in `/proc`. Also:
//! the profile is `stack.toml` with only the real-time keys changed, and a run's summary
//! accounts for every process's CPU time and context switches.

use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

use latency_tests::{serial, service_pid, soccer_bin, unique_prefix, workspace_root, Cleanup};

/// One thread as the kernel sees it.
#[derive(Debug)]
struct Thread {
    comm: String,
    /// `SCHED_*` policy number (0 normal, 1 FIFO).
    policy: u32,
    rt_priority: u32,
    cpus: String,
}

fn threads(pid: i32) -> Vec<Thread> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(format!("/proc/{pid}/task"))
        .unwrap()
        .flatten()
    {
        let dir = e.path();
        let Ok(stat) = std::fs::read_to_string(dir.join("stat")) else {
            continue;
        };
        let Ok(status) = std::fs::read_to_string(dir.join("status")) else {
            continue;
        };
        let comm = stat[stat.find('(').unwrap() + 1..stat.rfind(')').unwrap()].to_string();
        // Fields after the name, from field 3 (state): rt_priority is field 40, policy 41.
        let rest: Vec<&str> = stat[stat.rfind(')').unwrap() + 2..].split(' ').collect();
        let field = |n: usize| rest[n - 3].parse::<u32>().unwrap();
        let cpus = status
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .unwrap()
            .trim()
            .to_string();
        out.push(Thread {
            comm,
            policy: field(41),
            rt_priority: field(40),
            cpus,
        });
    }
    out
}

/// Whether this process may use SCHED_FIFO (root or CAP_SYS_NICE with an RLIMIT_RTPRIO).
fn may_use_fifo() -> bool {
    let ok = std::thread::spawn(|| {
        let param = libc::sched_param { sched_priority: 1 };
        // SAFETY: this short-lived thread only; `param` is valid.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 }
    });
    ok.join().unwrap()
}

fn all_cpus() -> String {
    // SAFETY: sysconf has no memory effects.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if n == 1 {
        "0".into()
    } else {
        format!("0-{}", n - 1)
    }
}

#[test]
fn the_rt_profile_is_the_default_with_only_the_real_time_keys_changed() {
    let read = |f: &str| -> toml::Value {
        toml::from_str(&std::fs::read_to_string(workspace_root().join(f)).unwrap()).unwrap()
    };
    let (default, rt) = (read("config/stack.toml"), read("config/stack-rt.toml"));
    let mut rt = rt.as_table().unwrap().clone();
    let stack = rt["stack"].as_table_mut().unwrap();
    assert_eq!(stack.remove("rt_priority").unwrap().as_integer(), Some(30));
    assert_eq!(stack.remove("mlockall").unwrap().as_bool(), Some(true));
    let cores = |v: toml::Value| -> Vec<i64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_integer().unwrap())
            .collect()
    };
    assert_eq!(cores(stack.remove("helper_cpus").unwrap()), [0]);
    assert_eq!(cores(stack.remove("idle_poll_cpus").unwrap()), [0, 1]);
    assert_eq!(stack.remove("tick_spin_us").unwrap().as_integer(), Some(50));
    assert_eq!(
        rt["physics"]
            .as_table_mut()
            .unwrap()
            .remove("cpu")
            .unwrap()
            .as_integer(),
        Some(1)
    );
    for (section, core) in [("control", 1), ("vision", 0), ("strategy", 0)] {
        assert_eq!(
            rt[section]
                .as_table_mut()
                .unwrap()
                .remove("cpu")
                .unwrap()
                .as_integer(),
            Some(core),
            "{section}.cpu"
        );
    }
    for r in rt["robots"].as_array_mut().unwrap() {
        assert_eq!(
            r.as_table_mut()
                .unwrap()
                .remove("cpu")
                .unwrap()
                .as_integer(),
            Some(1)
        );
    }
    let mut default = default.as_table().unwrap().clone();
    let stack = default["stack"].as_table_mut().unwrap();
    assert_eq!(stack.remove("rt_priority").unwrap().as_integer(), Some(0));
    assert_eq!(stack.remove("mlockall").unwrap().as_bool(), Some(false));
    assert_eq!(toml::Value::Table(rt), toml::Value::Table(default));
}

#[test]
fn fifo_only_for_the_loops_that_keep_time_and_every_thread_where_the_profile_puts_it() {
    if !may_use_fifo() {
        println!("SKIPPED: this test process may not use SCHED_FIFO (needs root or CAP_SYS_NICE)");
        return;
    }
    if all_cpus() == "0" {
        println!("SKIPPED: one core; the profile places threads on two");
        return;
    }
    let _one = serial();
    let prefix = unique_prefix("rt");
    let _cleanup = Cleanup(prefix.clone());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = Command::new(soccer_bin())
        .arg("run")
        .arg("--config")
        .arg(workspace_root().join("config/stack-rt.toml"))
        .args([
            "--prefix",
            &prefix,
            "--duration",
            "6",
            "--opponent",
            "still",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let needle = out.display().to_string();
    // Every service up, its threads started: well inside the run.
    std::thread::sleep(Duration::from_secs(3));
    // The launcher keeps both cores from idling: one SCHED_IDLE (5) spinner on each.
    let mut spinners: Vec<(u32, String)> = threads(child.id() as i32)
        .into_iter()
        .filter(|t| t.comm.starts_with("idle-poll"))
        .map(|t| (t.policy, t.cpus))
        .collect();
    spinners.sort();
    assert_eq!(
        spinners,
        [(5, "0".to_string()), (5, "1".to_string())],
        "{spinners:?}"
    );
    let mut seen: BTreeMap<String, Vec<Thread>> = BTreeMap::new();
    for (name, binary, extra) in [
        ("field-sim", "field-sim", ""),
        ("vision", "vision", ""),
        ("strategy", "strategy", ""),
        ("control", "control", ""),
        ("srp-tx-0", "srp-tx", "--robot 0"),
        ("srp-tx-4", "srp-tx", "--robot 4"),
    ] {
        let pid =
            service_pid(&needle, binary, extra).unwrap_or_else(|| panic!("{name} is not running"));
        seen.insert(name.to_string(), threads(pid));
    }
    let status = child.wait().unwrap();
    assert!(status.success(), "soccer run: {status}");

    let mut fifo = Vec::new();
    for (service, ts) in &seen {
        for t in ts {
            let main = t.comm == *service || (service.starts_with("srp-tx") && t.comm == "srp-tx");
            let rt_loop = main
                && (["field-sim", "control"].contains(&service.as_str())
                    || service.starts_with("srp-tx"));
            let what = format!("{service}/{}: {t:?}", t.comm);
            if rt_loop {
                // Rate monotonic by how often the deadlines come: the 1 ms physics step
                // above the transmitters' slots (one every 3 ms) above control's 5 ms tick.
                let prio = match service.as_str() {
                    "field-sim" => 32,
                    "control" => 30,
                    _ => 31,
                };
                assert_eq!((t.policy, t.rt_priority), (1, prio), "{what}: SCHED_FIFO");
                assert_eq!(t.cpus, "1", "{what}: pinned to core 1");
                fifo.push(what);
            } else {
                assert_eq!(t.policy, 0, "{what}: the normal scheduler");
                // Every other thread off the real-time core.
                assert_eq!(t.cpus, "0", "{what}");
            }
        }
    }
    // field-sim, control and two transmitters; the helpers were there to be checked.
    assert_eq!(fifo.len(), 4, "{fifo:#?}");
    let fs: Vec<&str> = seen["field-sim"].iter().map(|t| t.comm.as_str()).collect();
    for helper in ["camera", "firmware-0", "firmware-4"] {
        assert!(fs.contains(&helper), "field-sim threads {fs:?}");
    }
    assert!(fs.iter().any(|c| c.starts_with("latency-")), "{fs:?}");

    // The summary accounts for every process's CPU use.
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let cpu = &summary["cpu"];
    let rows = cpu["processes"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    for n in [
        "field-sim",
        "vision",
        "strategy",
        "control",
        "srp-tx-0",
        "srp-tx-4",
        "soccer",
        "idle-poll",
    ] {
        assert!(names.contains(&n), "{names:?}");
    }
    let frames = cpu["frames"].as_u64().unwrap();
    assert!(frames > 100, "{cpu}");
    let mut sum = 0.0;
    for r in rows {
        let used = r["user_s"].as_f64().unwrap() + r["system_s"].as_f64().unwrap();
        assert!(used > 0.0, "{r}");
        // The total is the stack's own work, without the spinner's.
        if r["name"] != "idle-poll" {
            sum += used;
        }
        let switches =
            r["voluntary_switches"].as_u64().unwrap() + r["involuntary_switches"].as_u64().unwrap();
        let per_frame = r["switches_per_frame"].as_f64().unwrap();
        assert!(
            (per_frame - switches as f64 / frames as f64).abs() < 0.01,
            "{r}"
        );
    }
    let total = &cpu["total"];
    let total_s = total["user_s"].as_f64().unwrap() + total["system_s"].as_f64().unwrap();
    assert!((total_s - sum).abs() < 0.01, "{total} against {sum}");
    // The renderer and vision together are busy for a visible share of a core.
    let share = |n: &str| {
        rows.iter().find(|r| r["name"] == n).unwrap()["core_share"]
            .as_f64()
            .unwrap()
    };
    assert!(
        share("field-sim") > 0.005 && share("vision") > 0.005,
        "{cpu}"
    );
}
