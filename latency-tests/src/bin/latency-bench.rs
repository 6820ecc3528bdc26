//! `latency-bench --out DIR`: one-way latency of the cache-line floor, raw iceoryx2 (busy
//! polling and event wake-ups), this project's own hop, Unix domain sockets, UDP on
//! loopback and Zenoh's shared memory (with the `zenoh` feature), for a 64-byte message and
//! a 640 × 480 × 3 camera frame, `--reps` times, interleaved (each repetition measures
//! every transport once), reporting the median of the repetitions. Writes
//! `DIR/ipc-compare.json` and prints a table. The method is described in
//! `latency_tests::bench`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Parser;
use latency_tests::bench::{self, ConsumerArgs, RunOptions, Transport};

/// Repetitions of a default run.
const DEFAULT_REPS: u64 = 5;
/// Samples of the 64-byte message per transport and repetition in a default run.
const DEFAULT_SMALL_SAMPLES: u64 = 600;
/// Samples of the frame per transport and repetition in a default run.
const DEFAULT_FRAME_SAMPLES: u64 = 300;

/// One-way IPC latency, side by side: writes DIR/ipc-compare.json and prints a table.
#[derive(Debug, Parser)]
#[command(name = "latency-bench", version)]
struct Args {
    /// Folder for ipc-compare.json (created if missing).
    #[arg(long, value_name = "DIR", required_unless_present = "role")]
    out: Option<PathBuf>,
    /// Samples per transport and repetition for both payloads [default: 600 for 64 B, 300
    /// for the frame].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    samples: Option<u64>,
    /// Samples per transport and repetition for the frame (overrides --samples for it).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    frame_samples: Option<u64>,
    /// Samples discarded first, per transport and repetition.
    #[arg(long, value_name = "N", default_value_t = 100)]
    warmup: usize,
    /// Repetitions, interleaved: each measures every transport once at each size, and the
    /// report gives the median of the repetitions' percentiles.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_REPS,
          value_parser = clap::value_parser!(u64).range(1..=1000))]
    reps: u64,
    /// Pause between a message's acknowledgement and the next message, µs.
    #[arg(long, value_name = "US", default_value_t = 1000)]
    gap_us: u64,
    /// Run producer and consumers under SCHED_FIFO at this priority (1–99), so that other
    /// work on the machine does not preempt them; 0 keeps the normal scheduler.
    #[arg(long, value_name = "PRIO", default_value_t = 0,
          value_parser = clap::value_parser!(u8).range(0..=99))]
    rt_priority: u8,
    /// Only these transports (comma-separated) [default: all].
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    transports: Vec<Transport>,

    /// Internal: run as the consumer process of one transport.
    #[arg(long, hide = true, value_parser = ["consumer"])]
    role: Option<String>,
    /// Internal: the consumer's transport.
    #[arg(long, hide = true, requires = "role")]
    transport: Option<Transport>,
    /// Internal: the consumer's message size.
    #[arg(long, hide = true, requires = "role")]
    payload: Option<usize>,
    /// Internal: the stack prefix.
    #[arg(long, hide = true, requires = "role")]
    prefix: Option<String>,
    /// Internal: where the producer is.
    #[arg(long, hide = true, requires = "role", default_value = "")]
    endpoint: String,
    /// Internal: the consumer's core.
    #[arg(long, hide = true, requires = "role")]
    core: Option<usize>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("latency-bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<ExitCode> {
    if args.role.is_some() {
        let (Some(transport), Some(payload), Some(prefix)) =
            (args.transport, args.payload, args.prefix)
        else {
            bail!("--role consumer needs --transport, --payload and --prefix");
        };
        bench::run_consumer(&ConsumerArgs {
            transport,
            payload,
            prefix,
            endpoint: args.endpoint,
            core: args.core,
            rt_priority: args.rt_priority,
        })?;
        return Ok(ExitCode::SUCCESS);
    }
    let out = args.out.context("--out DIR is required")?;
    let opts = RunOptions {
        small_samples: args.samples.unwrap_or(DEFAULT_SMALL_SAMPLES) as usize,
        frame_samples: args
            .frame_samples
            .or(args.samples)
            .unwrap_or(DEFAULT_FRAME_SAMPLES) as usize,
        warmup: args.warmup,
        gap: Duration::from_micros(args.gap_us),
        transports: if args.transports.is_empty() {
            Transport::ALL.to_vec()
        } else {
            args.transports
        },
        rt_priority: args.rt_priority,
        reps: args.reps as usize,
    };
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let report = bench::run(&opts)?;
    let path = out.join("ipc-compare.json");
    let json = serde_json::to_string_pretty(&report.to_json())?;
    std::fs::write(&path, json + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    print!("{}", report.table());
    println!("\nwritten: {}", path.display());
    let failed = report.failures();
    if !failed.is_empty() {
        for e in failed {
            eprintln!(
                "latency-bench: {} at {} B failed",
                e.transport.id(),
                e.payload_bytes
            );
        }
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
