"""The aggregation of latency-tests/perf.sh: reads every run's summary.json and machine.json
and latency-bench's ipc-compare.json, writes DIR/perf.json and DIR/perf.md and prints the
table. Medians over the repetitions; each run's own figures stay in perf.json.

    python3 latency-tests/perf_report.py DIR REPS SECONDS BESIDE
"""

import json
import os
import statistics
import sys

HOPS = ["camera", "camera_to_vision", "vision", "vision_to_strategy", "strategy",
        "strategy_to_control", "control", "control_to_tx", "tx_slot_wait", "tx_write", "link",
        "end_to_end", "capture_to_robot"]
LOOPS = ["control", "physics", "srp-tx"]


def load(path):
    with open(path) as f:
        return json.load(f)


def run_figures(d):
    s = load(os.path.join(d, "summary.json"))
    lat = s.get("latency_us") or {}
    hops = dict(lat.get("hops", {}))
    if "end_to_end" in lat:
        hops["end_to_end"] = lat["end_to_end"]
    loops = {}
    for name, l in (s.get("loops") or {}).items():
        count = l.get("count") or 0
        loops[name] = {"p50_us": l["p50"], "p99_us": l["p99"], "max_us": l["max"],
                       "count": count, "overruns": l.get("overruns"),
                       "overruns_per_10k": (l["overruns"] / count * 1e4) if count and l.get("overruns") is not None else None}
    cpu = s["cpu"]
    return {
        "hops": {h: {"p50_us": hops[h]["p50"], "p99_us": hops[h]["p99"], "count": hops[h]["count"]}
                 for h in HOPS if h in hops},
        "loops": loops,
        "cpu": {r["name"]: {k: r[k] for k in ("user_s", "system_s", "core_share", "switches_per_frame")}
                for r in cpu["processes"] + [cpu["total"]]},
        "frames": s["frames"],
        "vision_error": s["vision_error"],
        "score": s["score"],
        "fifo_refused": any("SCHED_FIFO" in line and "refused" in line
                            for line in open(d + ".log", errors="replace")),
        "machine": load(os.path.join(d, "machine.json")),
    }


def median_of(runs, path):
    vals = []
    for r in runs:
        v = r
        for k in path:
            v = v.get(k) if isinstance(v, dict) else None
            if v is None:
                break
        if isinstance(v, (int, float)):
            vals.append(v)
    return statistics.median(vals) if vals else None


def main():
    out, reps, seconds, beside = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4] == "1"
    loads = ["idle"] + (["beside"] if beside else [])
    runs = {}
    for load_kind in loads:
        for profile in ("default", "rt"):
            runs[(load_kind, profile)] = [run_figures(os.path.join(out, f"{load_kind}-{profile}-{i}"))
                                          for i in range(1, reps + 1)]
    med = {}
    for key, rs in runs.items():
        m = {"hops": {}, "loops": {}, "cpu": {}}
        for h in HOPS:
            m["hops"][h] = {q: median_of(rs, ["hops", h, q]) for q in ("p50_us", "p99_us")}
        for l in LOOPS:
            m["loops"][l] = {q: median_of(rs, ["loops", l, q])
                             for q in ("p50_us", "p99_us", "max_us", "overruns_per_10k")}
            m["loops"][l]["overruns"] = sum(r["loops"].get(l, {}).get("overruns") or 0 for r in rs)
            m["loops"][l]["count"] = sum(r["loops"].get(l, {}).get("count") or 0 for r in rs)
        for p in rs[0]["cpu"]:
            m["cpu"][p] = {q: median_of(rs, ["cpu", p, q]) for q in ("core_share", "switches_per_frame")}
        m["vision_error"] = {q: median_of(rs, ["vision_error", q])
                             for q in ("ball_mm_p99", "robot_mm_p99", "heading_deg_p99")}
        m["machine"] = {q: median_of(rs, ["machine", q]) for q in ("load_avg_1m", "busy_share", "steal_share")}
        m["fifo_refused"] = any(r["fifo_refused"] for r in rs)
        med[key] = m

    bench = load(os.path.join(out, "bench", "ipc-compare.json"))
    frame = max(e["payload_bytes"] for e in bench["entries"])

    def p50(transport, size):
        for e in bench["entries"]:
            if e["transport"] == transport and e["payload_bytes"] == size and "p50_ns" in e:
                return e["p50_ns"]
        return None
    raw, own = p50("iceoryx2-event", frame), p50("own-hop", frame)
    small_raw, small_own = p50("iceoryx2-event", 64), p50("own-hop", 64)
    bench_fig = {"frame_bytes": frame, "raw_p50_ns": raw, "own_p50_ns": own,
                 "frame_ratio": own / raw if raw and own else None,
                 "small_ratio": small_own / small_raw if small_raw and small_own else None,
                 "machine": load(os.path.join(out, "bench", "machine.json")),
                 "repetitions": bench.get("settings", {}).get("repetitions")}

    d, r = med[("idle", "default")], med[("idle", "rt")]
    checks = []

    def check(what, value, bound, unit=""):
        ok = value is not None and value <= bound
        checks.append({"check": what, "value": value, "bound": bound, "met": ok})
        return f"| {what} | {'—' if value is None else f'{value:.3g}{unit}'} | ≤ {bound:g}{unit} | {'met' if ok else 'NOT met'} |"
    rows = [check("end_to_end p50, default, idle", d["hops"]["end_to_end"]["p50_us"], 800, " µs"),
            check("end_to_end p99, default, idle", d["hops"]["end_to_end"]["p99_us"], 1500, " µs"),
            check("vision p50, default, idle", d["hops"]["vision"]["p50_us"], 250, " µs"),
            check("camera p50, default, idle", d["hops"]["camera"]["p50_us"], 250, " µs")]
    for l in LOOPS:
        rows.append(check(f"loop lateness p99 {l}, RT profile, idle", r["loops"][l]["p99_us"], 50, " µs"))
    if beside:
        rb = med[("beside", "rt")]
        for l in LOOPS:
            rows.append(check(f"loop lateness p99 {l}, RT profile, build beside", rb["loops"][l]["p99_us"], 200, " µs"))
    rows.append(check("physics overruns per 10 000 steps, RT profile, idle", r["loops"]["physics"]["overruns_per_10k"], 1))
    rows.append(check("frame hop own / raw iceoryx2 p50 (median of interleaved repetitions)", bench_fig["frame_ratio"], 1.05, "×"))

    def fmt(v, digits=0):
        return "—" if v is None else f"{v:.{digits}f}"
    md = [f"# Performance ({reps} repetitions of {seconds:.0f} s per profile and load, alternating; medians)", ""]
    md.append("| hop, µs | " + " | ".join(f"{l} {p} p50 / p99" for (l, p) in med) + " |")
    md.append("|---|" + "---:|" * len(med))
    for h in HOPS:
        md.append(f"| {h} | " + " | ".join(f"{fmt(m['hops'][h]['p50_us'])} / {fmt(m['hops'][h]['p99_us'])}" for m in med.values()) + " |")
    md += ["", "| loop lateness, µs | " + " | ".join(f"{l} {p} p99 / max / overruns" for (l, p) in med) + " |",
           "|---|" + "---:|" * len(med)]
    for l in LOOPS:
        md.append(f"| {l} | " + " | ".join(
            f"{fmt(m['loops'][l]['p99_us'])} / {fmt(m['loops'][l]['max_us'])} / {m['loops'][l]['overruns']} of {m['loops'][l]['count']}"
            for m in med.values()) + " |")
    md += ["", "| CPU, share of one core (context switches per frame) | " + " | ".join(f"{l} {p}" for (l, p) in med) + " |",
           "|---|" + "---:|" * len(med)]
    # Every process any run had (the RT profile's idle-poll spinner too), the total last.
    names = list(dict.fromkeys(p for m in med.values() for p in m["cpu"] if p != "total")) + ["total"]

    def cpu_cell(m, p):
        c = m["cpu"].get(p)
        if c is None:
            return "–"
        return f"{fmt((c.get('core_share') or 0) * 100, 1)} % ({fmt(c.get('switches_per_frame'), 1)})"
    for p in names:
        md.append(f"| {p} | " + " | ".join(cpu_cell(m, p) for m in med.values()) + " |")
    md += ["", "| vision error p99 | " + " | ".join(f"{l} {p}" for (l, p) in med) + " |", "|---|" + "---:|" * len(med)]
    for q, unit in (("ball_mm_p99", "mm"), ("robot_mm_p99", "mm"), ("heading_deg_p99", "°")):
        md.append(f"| {q.split('_')[0]} | " + " | ".join(f"{fmt(m['vision_error'][q], 2)} {unit}" for m in med.values()) + " |")
    md += ["", "| machine during the runs | " + " | ".join(f"{l} {p}" for (l, p) in med) + " |", "|---|" + "---:|" * len(med),
           "| load average (1 min) | " + " | ".join(fmt(m["machine"]["load_avg_1m"], 2) for m in med.values()) + " |",
           "| CPU busy | " + " | ".join(f"{fmt(m['machine']['busy_share'] * 100, 1)} %" for m in med.values()) + " |",
           "| steal | " + " | ".join(f"{fmt(m['machine']['steal_share'] * 100, 2)} %" for m in med.values()) + " |", ""]
    md.append(f"latency-bench, {bench_fig['frame_bytes']} B frame: own hop {fmt((own or 0) / 1e3, 1)} µs, raw iceoryx2-event "
              f"{fmt((raw or 0) / 1e3, 1)} µs p50, ratio {fmt(bench_fig['frame_ratio'], 3)}; 64 B ratio {fmt(bench_fig['small_ratio'], 3)}"
              f" (load {fmt(bench_fig['machine']['load_avg_1m'], 2)}, steal {fmt(bench_fig['machine']['steal_share'] * 100, 2)} %)")
    if any(m["fifo_refused"] for m in med.values()):
        md.append("")
        md.append("**SCHED_FIFO was refused** in some runs (no root or CAP_SYS_NICE): the RT columns ran under the normal scheduler.")
    md += ["", f"machine: {os.cpu_count()} cores", "", "| Done when | measured | bound | |", "|---|---:|---:|---|"] + rows
    result = {"reps": reps, "seconds": seconds, "order": "default, rt alternating; idle first, then with the build beside",
              "cores": os.cpu_count(),
              "runs": {f"{l}-{p}": rs for (l, p), rs in runs.items()},
              "median": {f"{l}-{p}": m for (l, p), m in med.items()},
              "bench": bench_fig, "checks": checks}
    with open(os.path.join(out, "perf.json"), "w") as f:
        json.dump(result, f, indent=2)
    with open(os.path.join(out, "perf.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print("\n".join(md))


main()
