#!/usr/bin/env bash
# A recording checked by an independent reader: records a short live run
# (`soccer run --record`, with every 30th camera frame), then opens the file with the Python
# MCAP libraries (mcap, mcap-ros2-support: pinned below, in the virtual environment the
# Python examples use) and compares what they decode with the run's summary.json
# (.ci/python_mcap_check.py). Needs the release binaries (the README's test command builds
# them).
set -euo pipefail
cd "$(dirname "$0")/.."

prefix=${PYMCAP_PREFIX:-pymcap}
duration=${PYMCAP_DURATION:-10}
venv=target/python-examples/venv
work=target/python-mcap
soccer=target/release/soccer

need_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }
if ! python3 -c 'import ensurepip, venv' >/dev/null 2>&1; then
    echo "installing python3-venv"
    need_root apt-get update -qq
    need_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
fi
mkdir -p "$(dirname "$venv")"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
py="$venv/bin/python"
"$py" -m pip install -q --disable-pip-version-check mcap==1.6.0 mcap-ros2-support==0.6.0

rm -rf "$work"
mkdir -p "$work"
if ! "$soccer" run --prefix "$prefix" --duration "$duration" --opponent still --out "$work/run" \
    --record "$work/run.mcap" --record-frames 30 >"$work/run.log" 2>&1; then
    cat "$work/run.log" >&2
    echo "error: soccer run --record failed" >&2
    exit 1
fi
grep '^recording:' "$work/run.log"
"$py" .ci/python_mcap_check.py --mcap "$work/run.mcap" --summary "$work/run/summary.json" \
    --control "$work/run/proc/control.json"
