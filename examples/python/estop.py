#!/usr/bin/env python3
"""Sends the emergency stop to a running stack and waits for control to confirm it.

    python3 examples/python/estop.py [--prefix P] [--status-root soccer/observe|soccer] [--timeout S]
                                     [--json]

It publishes an EStop (README: `EStop`, t_ns = CLOCK_MONOTONIC ns, pid) on
`soccer/control/estop` every 5 ms until control's status (`<root>/control/status`,
ControlStatus) reports mode `estop` with the latch set, as `soccer estop` does, at most
`--timeout` seconds. Control writes the prefix's latch itself for every stop it receives, so
the robots stay stopped, across restarts, until `soccer estop --release`.

Exit code 0 once control confirms, 1 if it does not within the timeout. `--json` prints the
outcome as one JSON object (`confirmed`, `ms`, `requests`, `confirmed_ns`: CLOCK_MONOTONIC).
"""

import argparse
import json
import os
import sys
import time

import iceoryx2 as iox2

import soccer_ipc
from soccer_payloads import CONTROL_MODE_ESTOP, CONTROL_MODES, ControlStatus, EStop, enum_name

ESTOP_SERVICE = "soccer/control/estop"
RESEND_S = 0.005


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    soccer_ipc.add_stack_arguments(p)
    p.add_argument("--status-root", default=soccer_ipc.RELAY_ROOT,
                   help="where control's status is read: soccer/observe (the relay, default) or soccer")
    p.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for control (default 2)")
    p.add_argument("--json", action="store_true", help="the outcome as one JSON object")
    args = p.parse_args()

    node = soccer_ipc.node(args, "py-estop")
    publisher = soccer_ipc.open_pubsub(node, ESTOP_SERVICE, EStop).publisher_builder().create()
    status_service = f"{args.status_root.rstrip('/')}/control/status"
    status = soccer_ipc.open_pubsub(node, status_service, ControlStatus).subscriber_builder().create()

    start = time.monotonic()
    sent = 0
    last_mode = None
    try:
        while time.monotonic() - start < args.timeout:
            request = EStop(t_ns=time.monotonic_ns(), pid=os.getpid())
            publisher.send_copy(request)
            sent += 1
            resend = time.monotonic() + RESEND_S
            while time.monotonic() < resend:
                sample = status.receive()
                if sample is None:
                    node.wait(iox2.Duration.from_micros(500))
                    continue
                s = sample.payload().contents
                last_mode = s.mode
                if s.mode == CONTROL_MODE_ESTOP and s.estop_latched:
                    ms = (time.monotonic() - start) * 1e3
                    if args.json:
                        print(json.dumps({"confirmed": True, "ms": round(ms, 1), "requests": sent,
                                          "confirmed_ns": time.monotonic_ns()}), flush=True)
                        return 0
                    print(f"emergency stop: control of stack {args.prefix!r} confirmed (mode estop, latched) "
                          f"after {ms:.1f} ms and {sent} request(s); latched until "
                          f"`soccer estop --release --prefix {args.prefix}`", flush=True)
                    return 0
    except (iox2.NodeWaitFailure, KeyboardInterrupt):
        return 1
    if args.json:
        print(json.dumps({"confirmed": False, "requests": sent}), flush=True)
    seen = "no status" if last_mode is None else f"last mode {enum_name(CONTROL_MODES, last_mode)}"
    print(f"error: {sent} request(s) sent, but control of stack {args.prefix!r} did not confirm within "
          f"{args.timeout} s ({seen} on {status_service})", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
