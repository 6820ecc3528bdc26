#!/usr/bin/env bash
# The Python examples (examples/python/) against a live stack: installs what they need
# (python3-venv if missing, then iceoryx2==0.10.0 in a virtual environment under target/),
# checks their payload classes against the README's byte tables, starts a stack, runs
# live.py through its run and estop.py in the middle, and compares what they printed with the
# stack's own record of the run (summary.json, control's exit report); the run is recorded,
# and truth_check.py's report of the recording is checked against the summary too. Needs the release
# binaries (the README's test command builds them). Leaves the prefix unlatched.
set -euo pipefail
cd "$(dirname "$0")/.."

prefix=${PYEX_PREFIX:-pyex}
# Where live.py reads and estop.py reads control's status: the launcher's relay, which
# costs the services nothing (soccer: the services themselves).
root=${PYEX_SERVICE_ROOT:-soccer/observe}
# live.py joins once the services' steady state has begun (1 s after the stack is ready), as
# a user attaching to a running stack does, and stays to the end: 30 s of it before the stop.
join_after=${PYEX_JOIN_AFTER:-3}
duration=${PYEX_DURATION:-42}
estop_after=${PYEX_ESTOP_AFTER:-30}
work=target/python-examples
venv=$work/venv
out=$work/run
soccer=target/release/soccer
latch=/tmp/soccer-stack-prefixes/$prefix/estop

need_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }
if ! python3 -c 'import ensurepip, venv' >/dev/null 2>&1; then
    echo "installing python3-venv"
    need_root apt-get update -qq
    need_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
fi
mkdir -p "$work"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check -r examples/python/requirements.txt
py="$venv/bin/python"
"$py" -c 'import importlib.metadata as m, sys; v = m.version("iceoryx2"); sys.exit(0 if v == "0.10.0" else f"iceoryx2 {v} installed, 0.10.0 wanted")'

"$py" examples/python/soccer_payloads.py README.md

release_latch() {
    # With no stack running, `soccer estop --release` removes the latch and exits 1.
    "$soccer" estop --release --yes --prefix "$prefix" >/dev/null 2>&1 || true
}
stack=
live=
cleanup() {
    for p in $live $stack; do
        kill -INT "$p" 2>/dev/null || true
    done
    for p in $live $stack; do
        wait "$p" 2>/dev/null || true
    done
    release_latch
}
trap cleanup EXIT
release_latch

rm -rf "$out"
"$soccer" run --prefix "$prefix" --duration "$duration" --opponent still --out "$out" \
    --record "$work/run.mcap" >"$work/run.log" 2>&1 &
stack=$!
for _ in $(seq 300); do
    [ -e "$out/proc/stack.ready" ] && break
    kill -0 "$stack" 2>/dev/null || { cat "$work/run.log" >&2; echo "error: the stack did not start" >&2; exit 1; }
    sleep 0.1
done
[ -e "$out/proc/stack.ready" ] || { echo "error: the stack was not ready within 30 s" >&2; exit 1; }

sleep "$join_after"
# live.py reads until the stack has stopped (nothing new for 2 s).
"$py" examples/python/live.py --prefix "$prefix" --service-root "$root" --json --rate 5 --until-gone 2 \
    >"$work/live.jsonl" 2>"$work/live.err" &
live=$!
"$py" examples/python/live.py --prefix "$prefix" --service-root "$root" --seconds 2 | tail -n 3
sleep "$estop_after"
"$py" examples/python/estop.py --prefix "$prefix" --status-root "$root" --json | tee "$work/estop.json"

wait "$stack" || { cat "$work/run.log" >&2; echo "error: soccer run failed" >&2; exit 1; }
stack=
wait "$live" || { cat "$work/live.err" >&2; echo "error: live.py failed" >&2; exit 1; }
live=
release_latch
[ ! -e "$latch" ] || { echo "error: $latch is still there" >&2; exit 1; }

(cd examples/python && "../../$py" truth_check.py --json "../../$work/run.mcap") >"$work/truth.json"
"$py" .ci/python_examples_check.py --summary "$out/summary.json" --control "$out/proc/control.json" \
    --live "$work/live.jsonl" --estop "$work/estop.json" --truth "$work/truth.json"
