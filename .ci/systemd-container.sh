#!/usr/bin/env bash
# deploy/systemd/soccer@.service under a real systemd: a minimal Debian booted with
# systemd-nspawn, the release binaries bind-mounted read-only at /opt/soccer-stack/bin.
#
#   1. `systemctl start soccer@ci` returns once the launcher said READY=1: the unit is active;
#   2. 20 s later it is still active, never restarted: the watchdog is fed;
#   3. an emergency stop is latched, the launcher is SIGSTOPped: systemd's watchdog kills the
#      unit and restarts it, and the restarted stack starts with the stop still latched;
#   4. `systemctl stop` is the ordered stop: every robot's last frame is a closing frame, and
#      it ends within TimeoutStopSec with nothing killed;
#   5. the journal has the launcher's lines at their levels.
# The container is powered off at the end, whatever failed. Needs root (CI runs as root).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
bins="$repo/target/release"
unit=soccer@ci.service

say() { echo "systemd-container: $*"; }
fail() {
    echo "systemd-container: FAILED: $*" >&2
    exit 1
}

[ "$(id -u)" -eq 0 ] || fail "needs root (debootstrap, systemd-nspawn)"
[ -x "$bins/soccer" ] || fail "$bins/soccer is missing: cargo build --release --workspace --bins"

missing=()
command -v debootstrap >/dev/null || missing+=(debootstrap)
command -v systemd-nspawn >/dev/null || missing+=(systemd-container)
command -v nsenter >/dev/null || missing+=(util-linux)
command -v pgrep >/dev/null || missing+=(procps)
if [ ${#missing[@]} -gt 0 ]; then
    say "installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# The container runs the host's binaries: the same Debian release, so the same glibc.
. /etc/os-release
suite=${VERSION_CODENAME:-bookworm}
rootfs=${SOCCER_CONTAINER_ROOTFS:-$repo/target/systemd-container/$suite}
if [ ! -x "$rootfs/lib/systemd/systemd" ]; then
    say "debootstrap $suite into $rootfs"
    rm -rf "$rootfs.partial"
    mkdir -p "$(dirname "$rootfs")"
    t0=$(date +%s)
    debootstrap --variant=minbase --include=systemd,systemd-sysv,dbus "$suite" \
        "$rootfs.partial" http://deb.debian.org/debian >"$rootfs.log" 2>&1 ||
        fail "debootstrap (see $rootfs.log)"
    mv "$rootfs.partial" "$rootfs"
    say "debootstrap took $(($(date +%s) - t0)) s"
fi

# What an earlier run of this script left: the latch, reports, iceoryx2 state.
rm -rf "$rootfs/tmp/soccer-stack-prefixes" "$rootfs/tmp/soccer-stack" \
    "$rootfs/tmp/iceoryx2" "$rootfs/var/lib/soccer-stack"
install -D -m 0644 deploy/systemd/soccer@.service "$rootfs/etc/systemd/system/soccer@.service"
install -D -m 0644 config/stack.toml "$rootfs/etc/soccer-stack/stack.toml"
mkdir -p "$rootfs/opt/soccer-stack/bin"
# A console login or network setup is not wanted: boot to the services only.
ln -sf /dev/null "$rootfs/etc/systemd/system/console-getty.service"
ln -sf /dev/null "$rootfs/etc/systemd/system/systemd-networkd.service"

# The container's PID 1: a descendant of systemd-nspawn that is PID 1 in its own PID
# namespace (the last field of NSpid) and has exec'd the container's init (no longer
# nspawn's image). Looked up afresh at every poll. The earlier lookup took it once and for
# all, and could take a process nspawn forks while it sets up; a fresh CI machine once saw
# an empty state for the whole 60 s wait, with no log to say why (now printed).
find_leader() {
    local todo=("$nspawn") found="" pid kid
    while [ ${#todo[@]} -gt 0 ]; do
        pid=${todo[0]}
        todo=("${todo[@]:1}")
        for kid in $(pgrep -P "$pid" 2>/dev/null); do
            if [ "$(awk '/^NSpid:/ { print $NF }' "/proc/$kid/status" 2>/dev/null)" = 1 ] &&
                [ "$(readlink "/proc/$kid/exe" 2>/dev/null)" != "$nspawn_exe" ]; then
                found=$kid
            else
                todo+=("$kid")
            fi
        done
    done
    echo "$found"
}
nspawn=""
leader=""
poweroff() {
    [ -n "$nspawn" ] || return 0
    if [ -n "$leader" ]; then
        nsenter -t "$leader" -a systemctl poweroff >/dev/null 2>&1 || true
    fi
    for _ in $(seq 1 100); do
        kill -0 "$nspawn" 2>/dev/null || break
        sleep 0.1
    done
    if kill -0 "$nspawn" 2>/dev/null; then
        kill -9 "$nspawn" 2>/dev/null || true
        say "the container did not power off within 10 s: killed"
    fi
    wait "$nspawn" 2>/dev/null || true
    nspawn=""
    leader=""
}
trap poweroff EXIT
ct() { nsenter -t "$leader" -a "$@"; }

# Boots the container and waits up to 120 s for its systemd to say running (or degraded).
# On failure it prints what nspawn and the container said, powers off, and returns 1.
boot() {
    local log t0 state=""
    log=$(mktemp)
    say "booting the container (log: $log)"
    t0=$(date +%s)
    systemd-nspawn --register=no --keep-unit --quiet -D "$rootfs" -b \
        --bind-ro="$bins:/opt/soccer-stack/bin" >"$log" 2>&1 </dev/null &
    nspawn=$!
    nspawn_exe=$(readlink -f "/proc/$nspawn/exe" 2>/dev/null || command -v systemd-nspawn)
    for _ in $(seq 1 240); do
        kill -0 "$nspawn" 2>/dev/null || break
        leader=$(find_leader)
        # Until its bus is up, systemctl cannot even ask.
        if [ -n "$leader" ]; then
            state=$(ct systemctl is-system-running 2>/dev/null || true)
            case "$state" in running | degraded) break ;; esac
        fi
        sleep 0.5
    done
    case "$state" in
    running | degraded)
        say "container systemd is $state after $(($(date +%s) - t0)) s (PID 1 is host pid $leader)"
        return 0
        ;;
    esac
    echo "systemd-container: the container did not boot in $(($(date +%s) - t0)) s:" \
        "state '${state}', PID 1 '${leader}', nspawn $(kill -0 "$nspawn" 2>/dev/null && echo alive || echo gone)" >&2
    echo "--- processes under systemd-nspawn (pid $nspawn)" >&2
    ps -o pid,ppid,stat,etime,args --ppid "$nspawn" >&2 || true
    [ -z "$leader" ] || ps -o pid,ppid,stat,etime,args --ppid "$leader" >&2 || true
    if [ -n "$leader" ]; then
        echo "--- systemctl list-jobs in the container" >&2
        timeout 5 nsenter -t "$leader" -a systemctl list-jobs --no-pager >&2 || true
    fi
    echo "--- the last 40 lines nspawn printed ($log)" >&2
    tail -40 "$log" | sed 's/\x1b\[[0-9;]*m//g' >&2 || true
    poweroff
    return 1
}
# A boot that failed is reported above with what it said, and tried once more: the
# container's boot is the harness, not what this script tests.
if ! boot; then
    say "the first boot failed (above): booting once more"
    boot || fail "container did not boot twice (see above)"
fi

# A value verify cannot parse is only a warning to it: any word from it fails.
said=$(ct systemd-analyze verify /etc/systemd/system/soccer@.service 2>&1) && [ -z "$said" ] ||
    fail "systemd-analyze verify in the container: $said"
ct systemctl daemon-reload

prop() { ct systemctl show -p "$1" --value "$unit"; }
# This boot's journal of the unit (the rootfs keeps the journals of earlier runs).
journal() { ct journalctl -b -u "$unit" --no-pager -o cat; }
# The journal lags a little behind what it records: ask for up to 5 s. Not `journal | grep
# -q`: grep quits at the first match, journalctl then dies of SIGPIPE, and under pipefail
# a match reads as a failure.
journal_has() {
    for _ in $(seq 1 25); do
        grep -q -- "$1" <<<"$(journal)" && return 0
        sleep 0.2
    done
    return 1
}
on_fail() {
    echo "--- systemctl status" >&2
    ct systemctl status --no-pager -l "$unit" >&2 || true
    echo "--- journal" >&2
    journal | tail -60 >&2 || true
}

# 1. Active once READY=1 arrived.
t0=$(date +%s.%N)
ct systemctl start "$unit" || { on_fail; fail "systemctl start"; }
ready_s=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }')
[ "$(prop ActiveState)" = active ] || { on_fail; fail "not active after start"; }
say "1. active ${ready_s} s after systemctl start (Type=notify: READY=1 came)"
say "   status: $(prop StatusText)"

# 2. Kept alive by the watchdog.
sleep 20
[ "$(prop ActiveState)" = active ] || { on_fail; fail "not active after 20 s"; }
[ "$(prop NRestarts)" = 0 ] || { on_fail; fail "restarted during 20 s: NRestarts=$(prop NRestarts)"; }
case "$(prop StatusText)" in *"every service alive"*) ;; *) on_fail; fail "status: $(prop StatusText)" ;; esac
say "2. active after 20 s, NRestarts=0, watchdog $(prop WatchdogUSec); status: $(prop StatusText)"

# 3. Latch the emergency stop, then hang the launcher: the watchdog kills the unit, systemd
#    restarts it, and the new stack starts latched.
ct env SOCCER_CONFIG=/etc/soccer-stack/stack.toml /opt/soccer-stack/bin/soccer estop --prefix ci ||
    { on_fail; fail "soccer estop"; }
first_pid=$(prop MainPID)
ct sh -c "kill -STOP $first_pid"
t0=$(date +%s)
for _ in $(seq 1 60); do
    sleep 1
    if [ "$(prop NRestarts)" = 1 ] && [ "$(prop ActiveState)" = active ]; then break; fi
done
[ "$(prop NRestarts)" = 1 ] && [ "$(prop ActiveState)" = active ] ||
    { on_fail; fail "not restarted after the launcher hung (NRestarts=$(prop NRestarts))"; }
[ "$(prop MainPID)" != "$first_pid" ] || fail "the same launcher"
# systemd's own word for it: "Watchdog timeout (limit 4s)!", then "Failed with result
# 'watchdog'" (the first is sometimes missing from the journal: either will do).
journal_has "Watchdog timeout\|Failed with result 'watchdog'" ||
    { on_fail; fail "no watchdog timeout in the journal"; }
journal_has "EMERGENCY STOP LATCHED" ||
    { on_fail; fail "the restarted stack did not start latched"; }
ct test -e /tmp/soccer-stack-prefixes/ci/estop || fail "the latch file is gone"
say "3. launcher SIGSTOPped: watchdog timeout, restarted in $(($(date +%s) - t0)) s, latch held"
# A robot can only be sent a closing frame over a link that is up: wait for all five.
for _ in $(seq 1 50); do
    case "$(prop StatusText)" in *"links 5/5"*) break ;; esac
    sleep 0.2
done
case "$(prop StatusText)" in *"control estop, links 5/5"*) ;; *) on_fail; fail "restarted stack not in estop with every link up: $(prop StatusText)" ;; esac
say "   status: $(prop StatusText)"

# 4. The ordered stop.
t0=$(date +%s.%N)
ct systemctl stop "$unit"
stop_s=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }')
[ "$(prop ActiveState)" != active ] || fail "still active after systemctl stop"
if grep -q "State 'stop-sigterm' timed out" <<<"$(journal)"; then fail "the stop timed out: killed"; fi
run=$(ct sh -c 'ls -d /var/lib/soccer-stack/ci/run-* | sort -t- -k2 -n | tail -1')
fieldsim=$(ct cat "$run/proc/field-sim.json")
robots=$(grep -o '"last_frame_closing": *\(true\|false\)' <<<"$fieldsim" || true)
[ "$(grep -c true <<<"$robots")" = 5 ] && ! grep -q false <<<"$robots" ||
    { ct ls /var/lib/soccer-stack/ci/ >&2; grep -A12 '"robots"' <<<"$fieldsim" >&2;
      ct cat "$run/supervisor.jsonl" >&2;
      fail "not every robot's last frame closed its link ($run): $robots"; }
grep -q '"estop":{"latched_at_start":true' <<<"$(tr -d ' \n' <"$rootfs$run/summary.json")" ||
    fail "the restarted run's summary does not say it started latched"
say "4. systemctl stop took ${stop_s} s (TimeoutStopSec $(prop TimeoutStopUSec)); every robot's last frame: closing"

# 5. Levels in the journal (the launcher's lines carry the journal's priority prefix).
prios=$(ct journalctl -b -u "$unit" --no-pager -o json --output-fields=PRIORITY,SYSLOG_IDENTIFIER |
    grep '"SYSLOG_IDENTIFIER":"soccer"' | grep -o '"PRIORITY":"[0-9]"' | sort | uniq -c)
grep -q '"PRIORITY":"6"' <<<"$prios" || fail "no info line from soccer in the journal: $prios"
grep -q '"PRIORITY":"4"' <<<"$prios" || fail "no warning line from soccer in the journal: $prios"
say "5. journal priorities of soccer's lines: $(tr -s ' \n' ' ' <<<"$prios")"
say "passed"
