"""The stack's payloads as ctypes structures, written from the byte tables in the README
("IPC payloads"), which shared-types/tests/layout.rs keeps true to the Rust structs.

Each payload class carries the iceoryx2 type name the stack gives it (`#[type_name(...)]` in
shared-types/src/payloads.rs); iceoryx2 matches a service by name, messaging pattern and the
payload's type name, size and alignment, so these must all agree with the stack's.

`python3 soccer_payloads.py README.md` checks every class below against the README's tables:
its size, and each field's offset and type.
"""

import ctypes
import re
import sys

u8 = ctypes.c_uint8
u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f32 = ctypes.c_float

# Enums travel as u8 (README, "IPC payloads").
CONTROL_MODES = ["connecting", "strategy", "safe", "stopped", "estop"]
GAME_PHASES = ["pre-game", "kickoff", "play", "stop", "halt"]
CONTROL_MODE_ESTOP = 4


def enum_name(names, value):
    """The name of an enum value, or the number if it is not one."""
    return names[value] if value < len(names) else f"unknown({value})"


class HopStamp(ctypes.Structure):
    _fields_ = [
        ("frame_no", u64),
        ("capture_ns", u64),
        ("recv_ns", u64),
        ("publish_ns", u64),
    ]


class DetectedRobot(ctypes.Structure):
    _fields_ = [
        ("x_mm", f32),
        ("y_mm", f32),
        ("heading_rad", f32),
        ("vx_mm_s", f32),
        ("vy_mm_s", f32),
        ("omega_rad_s", f32),
        ("id", u8),
        ("valid", u8),
        ("frames_unseen", u8),
        ("_reserved", u8),
    ]


class DetectedBall(ctypes.Structure):
    _fields_ = [
        ("x_mm", f32),
        ("y_mm", f32),
        ("vx_mm_s", f32),
        ("vy_mm_s", f32),
        ("valid", u8),
        ("frames_unseen", u8),
        ("_reserved", u8 * 2),
    ]


class Detections(ctypes.Structure):
    _fields_ = [
        ("stamp", HopStamp),
        ("ball", DetectedBall),
        ("ours", DetectedRobot * 5),
        ("theirs", DetectedRobot * 5),
        ("calibrated", u8),
        ("_reserved", u8 * 3),
    ]

    @staticmethod
    def type_name():
        return "soccer::Detections"


class GameState(ctypes.Structure):
    _fields_ = [
        ("t_ns", u64),
        ("match_clock_ms", u64),
        ("score_us", u32),
        ("score_them", u32),
        ("free_balls", u32),
        ("phase", u8),
        ("kickoff_team", u8),
        ("_reserved", u8 * 2),
    ]

    @staticmethod
    def type_name():
        return "soccer::GameState"


class ControlStatus(ctypes.Structure):
    _fields_ = [
        ("t_ns", u64),
        ("ticks", u64),
        ("takeovers", u32),
        ("stale_dropped", u32),
        ("mode", u8),
        ("ready", u8),
        ("in_play_mask", u8),
        ("link_up_mask", u8),
        ("estop_latched", u8),
        ("_reserved", u8 * 3),
    ]

    @staticmethod
    def type_name():
        return "soccer::ControlStatus"


class EStop(ctypes.Structure):
    _fields_ = [
        ("t_ns", u64),
        ("pid", u32),
        ("_reserved", u8 * 4),
    ]

    @staticmethod
    def type_name():
        return "soccer::EStop"


class TruthRobot(ctypes.Structure):
    _fields_ = [
        ("x_mm", f32),
        ("y_mm", f32),
        ("heading_rad", f32),
        ("left_mm_s", f32),
        ("right_mm_s", f32),
        ("left_ref_mm_s", f32),
        ("right_ref_mm_s", f32),
        ("command_frame_no", u32),
    ]


class TruthBall(ctypes.Structure):
    _fields_ = [
        ("x_mm", f32),
        ("y_mm", f32),
        ("vx_mm_s", f32),
        ("vy_mm_s", f32),
    ]


class GroundTruth(ctypes.Structure):
    """field-sim's truth at a frame's capture, for evaluation only (the recording's
    `soccer/sim/ground_truth`)."""

    _fields_ = [
        ("frame_no", u64),
        ("capture_ns", u64),
        ("sim_time_ns", u64),
        ("ball", TruthBall),
        ("ours", TruthRobot * 5),
        ("theirs", TruthRobot * 5),
        ("team_size", u8),
        ("command", u8 * 5),
        ("_reserved", u8 * 2),
    ]

    @staticmethod
    def type_name():
        return "soccer::GroundTruth"


PAYLOADS = [
    HopStamp,
    DetectedRobot,
    DetectedBall,
    Detections,
    GameState,
    ControlStatus,
    EStop,
    TruthRobot,
    TruthBall,
    GroundTruth,
]

_SCALARS = {u8: "u8", u32: "u32", u64: "u64", f32: "f32"}


def _type_text(t):
    """How the README's tables spell a field's type (its first word)."""
    if t in _SCALARS:
        return _SCALARS[t]
    if issubclass(t, ctypes.Array):
        return f"[{_type_text(t._type_)}; {t._length_}]"
    return t.__name__


def readme_tables(text):
    """{struct name: (size, [(offset, field, type)])} from the README's payload tables."""
    tables = {}
    pattern = re.compile(r"^`(\w+)` — (\d+) bytes\n\n\| offset \| field \| type \|\n\|[-:| ]+\|\n((?:\|.*\|\n)+)", re.M)
    for m in pattern.finditer(text):
        rows = []
        for line in m.group(3).splitlines():
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.append((int(cells[0]), cells[1].strip("`"), cells[2].split(" (")[0]))
        tables[m.group(1)] = (int(m.group(2)), rows)
    return tables


def check_against_readme(readme_text):
    """Every difference between the classes above and the README's tables, as lines."""
    tables = readme_tables(readme_text)
    problems = []
    for cls in PAYLOADS:
        name = cls.__name__
        if name not in tables:
            problems.append(f"{name}: no byte table in the README")
            continue
        size, rows = tables[name]
        if ctypes.sizeof(cls) != size:
            problems.append(f"{name}: {ctypes.sizeof(cls)} bytes here, {size} in the README")
        mine = [(getattr(cls, f).offset, f, _type_text(t)) for f, t in cls._fields_]
        if mine != rows:
            problems.append(f"{name}: fields here {mine}\n  README {rows}")
    return problems


if __name__ == "__main__":
    path = sys.argv[1] if len(sys.argv) > 1 else "README.md"
    with open(path, encoding="utf-8") as f:
        found = check_against_readme(f.read())
    for p in found:
        print(f"error: {p}", file=sys.stderr)
    if found:
        sys.exit(1)
    print(f"{len(PAYLOADS)} payload layouts agree with {path}")
