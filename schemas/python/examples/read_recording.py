"""Reads an MCAP recording of `sbw run` in Python: messages per topic, and the tracking error
e = δ_f − δ_d from the recorded sensor samples and references, checked against the
controller's own e in its telemetry.

    pip install './schemas/python[mcap]'
    python3 schemas/python/examples/read_recording.py out/local/local.mcap [--json]

Each channel carries its protobuf schema, so the generic protobuf decoder of the `mcap` package
reads every message. The loop's topics are column batches (`sbw_wire.recording.rows` turns one
into its samples: the fields of the wire message plus a `header` with source, sequence,
sim_time_ns, mono_time_ns); control and status are one message per sample. Telemetry comes
for one step in `controller.telemetry_every` (10 unless configured).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from typing import Dict


def read(path: str) -> dict:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from sbw_wire.recording import BATCH_SCHEMA, rows

    counts: Counter = Counter()
    angle: Dict[int, float] = {}
    delta_d: Dict[int, float] = {}
    telemetry_e: Dict[int, float] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, m in reader.iter_decoded_messages():
            signal = channel.topic.split("/", 2)[2]
            samples = rows(m) if schema.name == BATCH_SCHEMA else [None]
            for row in samples:
                counts[channel.topic] += 1
                if row is None:
                    continue
                t = row["header"]["sim_time_ns"]
                if signal == "sensor":
                    angle[t] = row["steering_angle"]
                elif signal == "reference":
                    delta_d[t] = row["delta_d"]
                elif signal == "telemetry":
                    telemetry_e[t] = row["e"]
    errors = [angle[t] - delta_d[t] for t in sorted(angle) if t in delta_d]
    mismatch = max((abs(angle[t] - delta_d[t] - e) for t, e in telemetry_e.items()
                    if t in angle and t in delta_d), default=0.0)
    return {
        "topics": dict(sorted(counts.items())),
        "tracking": {
            "samples": len(errors),
            "rmse": math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else None,
            "mae": max((abs(e) for e in errors), default=None),
            "telemetry_checked": len(telemetry_e),
            "telemetry_max_mismatch": mismatch,
        },
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("recording", help="an MCAP file of sbw run / sbw node recorder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args()
    try:
        out = read(args.recording)
    except (OSError, ValueError) as e:
        print(f"read_recording: {args.recording}: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(out))
        return 0
    for topic, n in out["topics"].items():
        print(f"{topic:<40} {n:>10} samples")
    t = out["tracking"]
    print(f"tracking error over {t['samples']} samples: RMSE {t['rmse']}, MAE {t['mae']}")
    print(f"telemetry e agrees with δ_f − δ_d to {t['telemetry_max_mismatch']:.1e} "
          f"({t['telemetry_checked']} steps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
