"""A controller in Python: the PID baseline of `sbw sim --controller pid`, closing the loop over
Zenoh in lockstep against `sbw node plant` (or a bridge).

    pip install './schemas/python[zenoh]'
    sbw node plant --config plant.toml      # zenoh, listening on tcp/127.0.0.1:7447
    python3 schemas/python/examples/pid_controller.py --connect tcp/127.0.0.1:7447 --rig local

What a controller node does, in a few lines: announce Ready on `sbw/<rig>/status/<name>` (the
plant starts when its `wait_for` nodes are Ready), answer every SensorSample with the
ActuatorCommand whose `answers` is the sample's sequence counter, and stop on Control::Stop. The
plant publishes the reference it scores against before each sample; this controller tracks that
one, so its run equals `sbw sim --controller pid` on the same scenario. The plant admits commands
only from its configured sources (`[sources] command = [2]`): `--source` must be one of them.

The law is `controller/src/pid.rs`, operation for operation (float arithmetic in the same order
gives the same doubles): a filtered derivative on the measurement, back-calculation anti-windup,
an output limit.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import sys
import threading
import time
from dataclasses import dataclass
from typing import Dict, Optional, Tuple

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import sbw_wire  # noqa: E402

# NodeRole / NodeState / ControlCommand wire values (schemas/WIRE.md).
ROLE_CONTROLLER = 1
STATE_READY, STATE_RUNNING, STATE_STOPPED = 1, 2, 6
COMMAND_STOP = 1
MODE_RUN = 0


@dataclass
class PidConfig:
    """PidConfig::default() of controller/src/pid.rs (the baseline `sbw sim` runs)."""

    ts: float = 1e-4
    kp: float = 1500.0
    ki: float = 30_000.0
    kd: float = 30.0
    n: float = 20.0
    output_limit: Optional[float] = 100.0


class Pid:
    """Parallel PID, derivative on the measurement filtered with Tf = Kd / (Kp N),
    back-calculation anti-windup with Tt = max(sqrt(Ti Kd / Kp), Ts), clamped output."""

    def __init__(self, c: PidConfig) -> None:
        self.c = c
        tf = c.kd / (c.kp * c.n) if c.kd > 0.0 else 0.0
        self.d_pole = tf / (tf + c.ts)
        self.d_gain = c.kd / (tf + c.ts)
        if c.ki == 0.0:
            self.tt = 1.0
        else:
            ti = c.kp / c.ki
            tt = math.sqrt(ti * c.kd / c.kp) if c.kd > 0.0 and c.kp > 0.0 else ti
            self.tt = max(tt, c.ts)
        self.integral = 0.0
        self.derivative = 0.0
        self.previous: Optional[float] = None

    def step(self, delta: float, delta_d: float) -> float:
        c = self.c
        r = delta_d - delta
        x = -delta
        previous = x if self.previous is None else self.previous
        self.derivative = self.d_pole * self.derivative + self.d_gain * (x - previous)
        self.previous = x
        # No feedforward: pid.rs adds its 0 first too (the same sum, the same double).
        u = 0.0 + c.kp * r + self.integral + self.derivative
        tau = u if c.output_limit is None else max(-c.output_limit, min(c.output_limit, u))
        di = c.ki * c.ts * r
        self.integral += di + (c.ts / self.tt) * (tau - u)
        return tau


class Node:
    """The controller's ports on a Zenoh session and its status heartbeat."""

    def __init__(self, session, rig: str, name: str, source: int) -> None:
        self.rig, self.source = rig, source
        self.inbox: "queue.Queue[Tuple[str, bytes]]" = queue.Queue()
        self.sequences: Dict[str, int] = {}
        self.publishers = {
            "command": session.declare_publisher(f"sbw/{rig}/command"),
            "status": session.declare_publisher(f"sbw/{rig}/status/{name}"),
        }
        self.subscribers = [
            session.declare_subscriber(
                f"sbw/{rig}/{topic}",
                lambda sample, topic=topic: self.inbox.put((topic, sample.payload.to_bytes())),
            )
            for topic in ("sensor", "reference", "control")
        ]
        self.state = STATE_READY
        self.commands = 0
        self.received = 0
        self.started = time.monotonic()
        self.done = threading.Event()
        self.heartbeat = threading.Thread(target=self._beat, daemon=True)
        self.heartbeat.start()

    def publish(self, topic: str, message: str, fields: dict, sim_time_ns: int) -> None:
        seq = self.sequences.get(topic, 0)
        self.sequences[topic] = seq + 1
        frame = sbw_wire.encode(message, fields, source=self.source, sequence=seq,
                                sim_time_ns=sim_time_ns, mono_time_ns=time.monotonic_ns())
        self.publishers[topic].put(frame)

    def status(self, beat: int) -> None:
        fields = {name: 0 for name, _ in sbw_wire.MESSAGES["NodeStatus"][1]}
        fields.update(role=ROLE_CONTROLLER, state=self.state, heartbeat=beat,
                      uptime_ms=int((time.monotonic() - self.started) * 1000),
                      published=self.commands, e2e_ok=self.received)
        self.publish("status", "NodeStatus", fields, 0)

    def _beat(self) -> None:
        beat = 0
        while not self.done.wait(0.0 if beat == 0 else 0.2):
            self.status(beat)
            beat += 1


def run(args: argparse.Namespace) -> int:
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    conf.insert_json5("listen/endpoints", json.dumps([]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    pid = Pid(PidConfig(ts=args.ts, kp=args.kp, ki=args.ki, kd=args.kd, n=args.n,
                        output_limit=None if args.no_limit else args.output_limit))
    with zenoh.open(conf) as session:
        node = Node(session, args.rig, args.name, args.source)
        try:
            return loop(node, pid, args)
        finally:
            node.done.set()
            node.state = STATE_STOPPED
            node.heartbeat.join()
            node.status(0)


def loop(node: Node, pid: Pid, args: argparse.Namespace) -> int:
    """Answers samples until Control::Stop; references are matched by their sample time."""
    references: Dict[int, float] = {}
    plant: Optional[int] = None
    waiting: Optional[Tuple[dict, dict]] = None
    idle = args.start_timeout_s
    while True:
        try:
            topic, frame = node.inbox.get(timeout=idle)
        except queue.Empty:
            print(f"pid_controller: no sample within {idle} s: is the plant running "
                  f"(rig {node.rig!r}, {args.connect})?", file=sys.stderr)
            return 3
        try:
            _, header, fields = sbw_wire.decode(frame)
        except ValueError as e:
            print(f"pid_controller: refused a {topic} frame: {e}", file=sys.stderr)
            continue
        if topic == "control":
            if fields["command"] == COMMAND_STOP and fields["target"] in (None, node.source):
                return 0
            continue
        # Pinned to the first rig side heard, as a Rust node with no configured source is.
        plant = header["source"] if plant is None else plant
        if header["source"] != plant:
            continue
        node.received += 1
        if topic == "reference":
            references[header["sim_time_ns"]] = fields["delta_d"]
        else:
            waiting = (header, fields)
        if waiting is not None and waiting[0]["sim_time_ns"] in references:
            header, fields = waiting
            waiting = None
            delta_d = references.pop(header["sim_time_ns"])
            torque = pid.step(fields["steering_angle"], delta_d)
            node.state = STATE_RUNNING
            node.publish("command", "ActuatorCommand",
                         dict(torque=torque, mode=MODE_RUN, answers=header["sequence"]),
                         header["sim_time_ns"])
            node.commands += 1
            idle = args.idle_timeout_s


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                   help="Zenoh endpoint of the plant, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--rig", default="local", help="rig name (topics sbw/<rig>/...)")
    p.add_argument("--name", default="controller", help="node name (its status topic)")
    p.add_argument("--source", type=int, default=2,
                   help="source id in every header (the plant's [sources] command)")
    p.add_argument("--ts", type=float, default=1e-4, help="control period Ts of the scenario (s)")
    p.add_argument("--kp", type=float, default=1500.0)
    p.add_argument("--ki", type=float, default=30_000.0)
    p.add_argument("--kd", type=float, default=30.0)
    p.add_argument("--n", type=float, default=20.0, help="derivative filter N")
    p.add_argument("--output-limit", type=float, default=100.0, help="|τ| limit (N·m)")
    p.add_argument("--no-limit", action="store_true", help="no output limit")
    p.add_argument("--start-timeout-s", type=float, default=120.0,
                   help="give up when the first sample does not come within this time")
    p.add_argument("--idle-timeout-s", type=float, default=30.0,
                   help="give up when samples stop for this long without a Stop")
    args = p.parse_args()
    for name in ("ts", "kp", "n", "output_limit", "start_timeout_s", "idle_timeout_s"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0.0):
            p.error(f"--{name.replace('_', '-')} = {v}: must be a positive number")
    for name in ("ki", "kd"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0.0):
            p.error(f"--{name} = {v}: must not be negative")
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
