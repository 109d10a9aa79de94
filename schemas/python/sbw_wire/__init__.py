"""Encoder/decoder of the sbw wire format (schemas/WIRE.md), standard library only.

Written from WIRE.md alone; the Rust test schemas/tests/golden.rs checks that the Rust encoder
produces exactly the bytes this module produces (`python3 -m sbw_wire` prints the vectors).

Install it with `pip install ./schemas/python` (add `[zenoh]` for the Zenoh binding the example
controller uses, `[mcap]` for reading recordings). With Zenoh, for example:

    import zenoh, sbw_wire
    s = zenoh.open(conf)
    s.declare_subscriber("sbw/rig1/sensor",
        lambda smp: print(sbw_wire.decode(smp.payload.to_bytes())))
    s.put("sbw/rig1/command", sbw_wire.encode("ActuatorCommand",
        {"torque": 1.0, "mode": 0, "answers": 42}, source=2, sequence=0))

`examples/pid_controller.py` closes the loop against `sbw node plant`;
`examples/read_recording.py` reads an MCAP recording of `sbw run`.
"""

from __future__ import annotations

import struct
from typing import Any, Dict, List, Tuple, Union

Kind = Union[str, Tuple[Any, ...]]
Fields = Dict[str, Any]

SCHEMA_VERSION = 3
HEADER = struct.Struct("<BBHIIQQI")  # 32 bytes
assert HEADER.size == 32
THETA_CAPACITY = 16


def crc32_autosar_bitwise(data: bytes, crc: int = 0xFFFFFFFF) -> int:
    """CRC-32/AUTOSAR (reflected polynomial 0xC8DF352F), bit by bit, as WIRE.md states it."""
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xC8DF352F if crc & 1 else crc >> 1
    return crc ^ 0xFFFFFFFF


def _crc_table() -> List[int]:
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ 0xC8DF352F if c & 1 else c >> 1
        table.append(c)
    return table


_CRC_TABLE = _crc_table()


def crc32_autosar(data: bytes, crc: int = 0xFFFFFFFF) -> int:
    """CRC-32/AUTOSAR, a byte at a time (eight times the bitwise speed, same result)."""
    table = _CRC_TABLE
    for b in data:
        crc = (crc >> 8) ^ table[(crc ^ b) & 0xFF]
    return crc ^ 0xFFFFFFFF


# --- postcard primitives -------------------------------------------------------------------------

def put_varint(out: bytearray, v: int) -> None:
    assert v >= 0
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return


def get_varint(buf: bytes, pos: int, bits: int) -> Tuple[int, int]:
    """Unsigned LEB128 of at most `bits` bits (32: at most 5 bytes, 64: at most 10)."""
    v = 0
    for i in range((bits + 6) // 7):
        if pos >= len(buf):
            raise ValueError("truncated varint")
        b = buf[pos]
        pos += 1
        v |= (b & 0x7F) << (7 * i)
        if not b & 0x80:
            if v >> bits:
                raise ValueError("varint overflow")
            return v, pos
    raise ValueError("varint too long")


# Field kinds: "f64", "u32", "u64", ("opt", kind), ("enum", n_variants), ("arr", kind, n), "theta"
MESSAGES: Dict[str, Tuple[int, List[Tuple[str, Kind]]]] = {
    "SensorSample": (1, [
        ("steering_angle", "f64"),
        ("motor_angle", ("opt", "f64")),
        ("motor_velocity", ("opt", "f64")),
        ("status", ("enum", 3)),
        ("friction_torque", ("opt", "f64")),
    ]),
    "ActuatorCommand": (2, [
        ("torque", "f64"),
        ("mode", ("enum", 3)),
        ("answers", "u32"),
    ]),
    "ReferenceSample": (3, [
        ("delta_d", "f64"),
        ("delta_d_dot", "f64"),
        ("delta_d_ddot", "f64"),
    ]),
    "ControllerTelemetry": (4, [
        ("answers", "u32"),
        ("e", "f64"),
        ("y_tilde", "f64"),
        ("e_hat", ("arr", "f64", 2)),
        ("tau_c", "f64"),
        ("tau_r", "f64"),
        ("tau_sm", "f64"),
        ("theta", "theta"),
        ("zeta", "f64"),
        ("varpi_hat", "f64"),
        ("sigma", "f64"),
        ("compute_time_ns", "u32"),
    ]),
    "Control": (5, [
        ("command", ("enum", 5)),
        ("target", ("opt", "u32")),
    ]),
    "NodeStatus": (6, [
        ("role", ("enum", 6)),
        ("state", ("enum", 8)),
        ("heartbeat", "u32"),
        ("uptime_ms", "u64"),
        ("published", "u64"),
        ("e2e_ok", "u64"),
        ("e2e_repeated", "u64"),
        ("e2e_wrong_sequence", "u64"),
        ("e2e_corrupt", "u64"),
        ("e2e_stale", "u64"),
        ("e2e_wrong_version", "u64"),
        ("e2e_lost", "u64"),
        ("e2e_foreign", "u64"),
        ("deadline_misses", "u64"),
        ("late", "u64"),
        ("timeouts", "u64"),
        ("iv_torque_limited", "u64"),
        ("iv_slew_limited", "u64"),
        ("iv_soft_limit_blocked", "u64"),
        ("iv_no_angle", "u64"),
        ("iv_watchdog_zero", "u64"),
        ("iv_watchdog_disable", "u64"),
        ("iv_estops", "u64"),
        ("iv_drive_faults", "u64"),
        ("iv_enable_refused", "u64"),
        ("iv_rejected_non_finite", "u64"),
        ("iv_rejected_stale", "u64"),
        ("iv_ignored_not_armed", "u64"),
        ("iv_controller_safe_requests", "u64"),
    ]),
}
BY_ID = {v[0]: k for k, v in MESSAGES.items()}


def _put(out: bytearray, kind: Kind, v: Any) -> None:
    if kind == "f64":
        out += struct.pack("<d", v)
    elif kind in ("u32", "u64"):
        put_varint(out, v)
    elif kind == "theta":
        assert len(v) <= THETA_CAPACITY
        put_varint(out, len(v))
        for x in v:
            out += struct.pack("<d", x)
    elif kind[0] == "opt":
        if v is None:
            out.append(0)
        else:
            out.append(1)
            _put(out, kind[1], v)
    elif kind[0] == "enum":
        assert 0 <= v < kind[1]
        put_varint(out, v)
    elif kind[0] == "arr":
        assert len(v) == kind[2]
        for x in v:
            _put(out, kind[1], x)
    else:
        raise ValueError(kind)


def _get(buf: bytes, pos: int, kind: Kind) -> Tuple[Any, int]:
    if kind == "f64":
        if pos + 8 > len(buf):
            raise ValueError("truncated f64")
        return struct.unpack_from("<d", buf, pos)[0], pos + 8
    if kind == "u32":
        return get_varint(buf, pos, 32)
    if kind == "u64":
        return get_varint(buf, pos, 64)
    if kind == "theta":
        n, pos = get_varint(buf, pos, 64)
        if n > THETA_CAPACITY:
            raise ValueError("theta too long")
        vals = []
        for _ in range(n):
            x, pos = _get(buf, pos, "f64")
            vals.append(x)
        return vals, pos
    if kind[0] == "opt":
        if pos >= len(buf):
            raise ValueError("truncated option")
        tag = buf[pos]
        if tag == 0:
            return None, pos + 1
        if tag == 1:
            return _get(buf, pos + 1, kind[1])
        raise ValueError("bad option tag")
    if kind[0] == "enum":
        v, pos = get_varint(buf, pos, 32)
        if v >= kind[1]:
            raise ValueError("bad enum variant")
        return v, pos
    if kind[0] == "arr":
        vals = []
        for _ in range(kind[2]):
            x, pos = _get(buf, pos, kind[1])
            vals.append(x)
        return vals, pos
    raise ValueError(kind)


def encode(name: str, fields: Fields, source: int, sequence: int,
           sim_time_ns: int = 0, mono_time_ns: int = 0) -> bytes:
    """One frame of message `name` (a key of MESSAGES) with the header fields given."""
    data_id, layout = MESSAGES[name]
    body = bytearray()
    for fname, kind in layout:
        _put(body, kind, fields[fname])
    head = HEADER.pack(SCHEMA_VERSION, data_id, len(body), source, sequence & 0xFFFFFFFF,
                       sim_time_ns, mono_time_ns, 0)
    crc = crc32_autosar(head[:28] + bytes(body))
    return head[:28] + struct.pack("<I", crc) + bytes(body)


def decode(frame: bytes) -> Tuple[str, Fields, Fields]:
    """Returns (name, header dict, fields dict); raises ValueError on a CORRUPT or
    WRONG_VERSION frame (sequence checks are the receiver's, see WIRE.md section 4)."""
    if len(frame) < 32:
        raise ValueError("CORRUPT: shorter than header")
    ver, did, blen, src, seq, sim, mono, crc = HEADER.unpack_from(frame, 0)
    if blen != len(frame) - 32:
        raise ValueError("CORRUPT: body_len")
    if crc32_autosar(frame[:28] + frame[32:]) != crc:
        raise ValueError("CORRUPT: crc")
    if ver != SCHEMA_VERSION:
        raise ValueError("WRONG_VERSION")
    if did not in BY_ID:
        raise ValueError("CORRUPT: data id")
    name = BY_ID[did]
    pos, out = 32, {}
    for fname, kind in MESSAGES[name][1]:
        out[fname], pos = _get(frame, pos, kind)
    if pos != len(frame):
        raise ValueError("CORRUPT: trailing bytes")
    header = dict(schema_version=ver, data_id=did, body_len=blen, source=src, sequence=seq,
                  sim_time_ns=sim, mono_time_ns=mono, crc=crc)
    return name, header, out


# --- golden vectors (keep in sync with schemas/tests/golden.rs) ----------------------------------

GOLDEN: List[Tuple[str, str, Fields, Fields]] = [
    ("sensor", "SensorSample",
     dict(steering_angle=0.3, motor_angle=5.25, motor_velocity=None, status=0,
          friction_torque=-1.5),
     dict(source=1, sequence=42, sim_time_ns=4_200_000, mono_time_ns=123_456_789_012)),
    ("command", "ActuatorCommand",
     dict(torque=-12.5, mode=0, answers=42),
     dict(source=2, sequence=300, sim_time_ns=4_200_000, mono_time_ns=123_456_799_999)),
    ("reference", "ReferenceSample",
     dict(delta_d=0.125, delta_d_dot=0.05, delta_d_ddot=-0.02),
     dict(source=3, sequence=0, sim_time_ns=0, mono_time_ns=1)),
    ("telemetry", "ControllerTelemetry",
     dict(answers=70_000, e=-0.001, y_tilde=0.0005, e_hat=[-0.0012, 0.03], tau_c=1.5,
          tau_r=-0.25, tau_sm=1.25, theta=[-420.0, -210.0, 0.0, 210.0, 420.0], zeta=0.0,
          varpi_hat=0.0, sigma=0.001, compute_time_ns=1500),
     dict(source=2, sequence=70_000, sim_time_ns=7_000_000_000, mono_time_ns=2**40)),
    ("status", "NodeStatus",
     dict(role=1, state=2, heartbeat=7, uptime_ms=1234, published=5000, e2e_ok=4999,
          e2e_repeated=0, e2e_wrong_sequence=0, e2e_corrupt=3, e2e_stale=0,
          e2e_wrong_version=0, e2e_lost=1, e2e_foreign=2, deadline_misses=0, late=2, timeouts=4,
          iv_torque_limited=0, iv_slew_limited=1, iv_soft_limit_blocked=2, iv_no_angle=0,
          iv_watchdog_zero=4, iv_watchdog_disable=5, iv_estops=0, iv_drive_faults=7,
          iv_enable_refused=8, iv_rejected_non_finite=0, iv_rejected_stale=10,
          iv_ignored_not_armed=11, iv_controller_safe_requests=0),
     dict(source=2, sequence=6, sim_time_ns=0, mono_time_ns=99)),
    ("control", "Control",
     dict(command=4, target=2),
     dict(source=100, sequence=0xFFFFFFFF, sim_time_ns=0, mono_time_ns=5)),
]

def golden_lines() -> List[str]:
    """The golden vectors as `tag: hex` lines (what `python3 -m sbw_wire` prints)."""
    assert crc32_autosar(b"123456789") == 0x1697D06A
    lines = []
    for tag, name, fields, meta in GOLDEN:
        frame = encode(name, fields, **meta)
        n, _h, f = decode(frame)
        assert n == name and f == fields, (f, fields)
        lines.append(f"{tag}: {frame.hex()}")
    return lines
