//! A run whose report folder's filesystem fills up part-way through: the run goes on, the
//! robots are unaffected, no report is left torn (each is whole or absent), and what could
//! not be written is listed in the printed summary and in summary.json, with exit code 1.
//! The small filesystem is a tmpfs the test mounts: it needs root (CI runs as root).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use latency_tests::{remove_prefix, soccer_bin, unique_prefix, workspace_root};
use serde_json::Value;

/// Unmounts (lazily) and removes the prefix's leftovers, whatever failed.
struct Mounted {
    dir: PathBuf,
    prefix: String,
}

impl Drop for Mounted {
    fn drop(&mut self) {
        let c = std::ffi::CString::new(self.dir.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid C string; detaching a mount this test made.
        unsafe { libc::umount2(c.as_ptr(), libc::MNT_DETACH) };
        remove_prefix(&self.prefix);
    }
}

fn mount_tmpfs(dir: &Path, size: &str) -> std::io::Result<()> {
    let target = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes()).unwrap();
    let opts = std::ffi::CString::new(format!("size={size},mode=0700")).unwrap();
    // SAFETY: valid C strings; mounting a fresh tmpfs on an empty folder of this test.
    let rc = unsafe {
        libc::mount(
            c"tmpfs".as_ptr(),
            target.as_ptr(),
            c"tmpfs".as_ptr(),
            0,
            opts.as_ptr().cast(),
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Writes `path` until the filesystem is full; returns the bytes written.
fn fill(path: &Path) -> u64 {
    let mut f = std::fs::File::create(path).unwrap();
    let chunk = vec![0x5au8; 64 * 1024];
    let mut n = 0;
    loop {
        match f.write(&chunk) {
            Ok(0) => break,
            Ok(k) => n += k as u64,
            Err(e) => {
                assert_eq!(e.raw_os_error(), Some(libc::ENOSPC), "{e}");
                break;
            }
        }
    }
    n
}

/// Every file under `dir`.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_disk_that_fills_during_the_run_tears_no_report_and_stops_no_robot() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: mounting a tmpfs needs root");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("small");
    std::fs::create_dir(&small).unwrap();
    let prefix = unique_prefix("full");
    mount_tmpfs(&small, "32m").expect("mount a tmpfs");
    let _mounted = Mounted {
        dir: small.clone(),
        prefix: prefix.clone(),
    };
    let out = small.join("run");
    let child = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(["run", "--prefix", &prefix, "--duration", "14"])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(5));
    let filled = fill(&small.join("filler"));
    let full_at = Instant::now();
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    eprintln!(
        "filled {filled} bytes; the run went on for {:?}",
        full_at.elapsed()
    );
    let context = format!("stdout:\n{stdout}\nstderr:\n{stderr}");

    assert_eq!(output.status.code(), Some(1), "{context}");
    assert!(stdout.contains("NOT WRITTEN"), "{context}");
    // summary.json fits in the room held for it, and says the same.
    let s: Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap())
        .expect("summary.json is whole");
    let unwritten = s["unwritten"].as_array().expect("a list of what was lost");
    assert!(!unwritten.is_empty());
    for u in unwritten {
        assert!(
            stdout.contains(u.as_str().unwrap()),
            "{u} printed: {context}"
        );
    }
    // The run went on, and the robots never noticed.
    assert_eq!(s["failure"], Value::Null, "{context}");
    assert_eq!(s["restarts"], 0, "{context}");
    assert_eq!(s["safety_violations"], 0);
    for p in s["processes"].as_array().unwrap() {
        assert_eq!(p["exit_code"], 0, "{p}: {context}");
        assert_eq!(
            p["report"], true,
            "every exit report fits its held room: {p}"
        );
    }
    let robots = s["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 5);
    for r in robots {
        assert!(r["accepted"].as_u64().unwrap() > 0, "{r}");
        assert_eq!(r["rejected"], 0, "{r}");
    }
    // Whole or absent: no temporary is left, every JSON file parses, every line of the
    // supervisor's log and of each latency log is whole.
    for f in files(&out) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            !name.contains(".tmp."),
            "a temporary left behind: {}",
            f.display()
        );
        let bytes = std::fs::read(&f).unwrap();
        if name.ends_with(".json") {
            serde_json::from_slice::<Value>(&bytes)
                .unwrap_or_else(|e| panic!("{} is torn: {e}", f.display()));
        } else if name.ends_with(".jsonl") {
            for line in String::from_utf8_lossy(&bytes).lines() {
                serde_json::from_str::<Value>(line)
                    .unwrap_or_else(|e| panic!("{}: torn line {line:?}: {e}", f.display()));
            }
        } else if name.ends_with(".hlog") {
            let log = runtime::latency::LogContents::parse(&f, &bytes);
            assert!(log.skipped.is_empty(), "{}: {:?}", f.display(), log.skipped);
        }
    }
}
