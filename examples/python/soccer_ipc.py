"""Joining a soccer stack from Python with the iceoryx2 package.

A stack's iceoryx2 resources carry its prefix (stack `soccer`: `iox2_soccer_`), which lives in
iceoryx2's config. The config file of a stack is what `soccer iox2-config --prefix P` prints;
the repository ships the default prefix's as config/iceoryx2.toml. iox2_config() loads it
with iceoryx2's own loader, so Python joins exactly the stack's iceoryx2 instance.

Services are only ever opened, never created: a service that does not exist is a stack that
is not running (or, for `soccer/observe/...`, a launcher without the relay).
"""

import os
import subprocess
import sys
import tempfile

import iceoryx2 as iox2

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
DEFAULT_PREFIX = "soccer"
# What observers read: the launcher's relay republishes the observable state under
# `soccer/observe/<name without "soccer/">`, so that watching costs the services nothing.
# `--service-root soccer` reads the services themselves (each reader joining costs the
# publishing process allocations; see the README).
RELAY_ROOT = "soccer/observe"
STACK_ROOT = "soccer"


def add_stack_arguments(parser):
    """The options every example takes."""
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help="the stack prefix (default soccer)")
    parser.add_argument(
        "--iox2-config",
        help="iceoryx2 config file of the stack (default: config/iceoryx2.toml for prefix "
        "soccer, else what `soccer iox2-config --prefix P` prints)",
    )
    parser.add_argument(
        "--soccer",
        default=os.path.join(REPO, "target", "release", "soccer"),
        help="the soccer binary, for `soccer iox2-config` (default target/release/soccer)",
    )


def iox2_config(args):
    """iceoryx2's config of the stack the arguments name, loaded by iceoryx2 from its file."""
    path = args.iox2_config
    if path is None and args.prefix == DEFAULT_PREFIX:
        path = os.path.join(REPO, "config", "iceoryx2.toml")
    if path is None:
        run = subprocess.run(
            [args.soccer, "iox2-config", "--prefix", args.prefix],
            capture_output=True,
            text=True,
            check=False,
        )
        if run.returncode != 0:
            sys.exit(f"error: {args.soccer} iox2-config --prefix {args.prefix}: {run.stderr.strip()}")
        with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
            f.write(run.stdout)
            path = f.name
        try:
            return iox2.config.from_file(iox2.FilePath.new(path))
        finally:
            os.unlink(path)
    return iox2.config.from_file(iox2.FilePath.new(path))


def node(args, name):
    """A node in the stack's iceoryx2 instance."""
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(f"{name}-{os.getpid()}"))
        .config(iox2_config(args))
        .create(iox2.ServiceType.Ipc)
    )


def open_pubsub(node_, service, payload):
    """The existing publish-subscribe service `service` of `payload` (a soccer_payloads
    class); exits with one line if it does not exist or does not match."""
    try:
        return node_.service_builder(iox2.ServiceName.new(service)).publish_subscribe(payload).open()
    except iox2.PublishSubscribeOpenError as e:
        sys.exit(f"error: cannot open {service} ({payload.type_name()}): {e!r}; is the stack running"
                 " under this prefix (and, for soccer/observe/..., with the relay)?")
