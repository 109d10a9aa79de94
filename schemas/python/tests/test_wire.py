"""Tests of sbw_wire: golden vectors, the CRC, and what a receiver must refuse."""

import math
import os
import random
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import sbw_wire  # noqa: E402
from sbw_wire import recording  # noqa: E402


class Crc(unittest.TestCase):
    def test_check_value(self) -> None:
        self.assertEqual(sbw_wire.crc32_autosar(b"123456789"), 0x1697D06A)
        self.assertEqual(sbw_wire.crc32_autosar_bitwise(b"123456789"), 0x1697D06A)

    def test_table_equals_bitwise(self) -> None:
        rng = random.Random(7)
        for n in range(0, 200, 7):
            data = bytes(rng.randrange(256) for _ in range(n))
            self.assertEqual(sbw_wire.crc32_autosar(data), sbw_wire.crc32_autosar_bitwise(data))


class Frames(unittest.TestCase):
    def test_golden_vectors_round_trip(self) -> None:
        lines = sbw_wire.golden_lines()
        self.assertEqual(len(lines), len(sbw_wire.GOLDEN))
        for line, (tag, name, fields, meta) in zip(lines, sbw_wire.GOLDEN):
            self.assertTrue(line.startswith(tag + ": "))
            frame = bytes.fromhex(line.split(": ")[1])
            got_name, header, got = sbw_wire.decode(frame)
            self.assertEqual((got_name, got), (name, fields))
            self.assertEqual(header["schema_version"], sbw_wire.SCHEMA_VERSION)
            for k, v in meta.items():
                self.assertEqual(header[k], v & 0xFFFFFFFF if k == "sequence" else v)

    def test_non_finite_doubles_cross_bit_for_bit(self) -> None:
        fields = dict(torque=math.nan, mode=1, answers=3)
        _, _, got = sbw_wire.decode(sbw_wire.encode("ActuatorCommand", fields, 2, 0))
        self.assertTrue(math.isnan(got["torque"]))
        fields = dict(delta_d=math.inf, delta_d_dot=-0.0, delta_d_ddot=5e-324)
        _, _, got = sbw_wire.decode(sbw_wire.encode("ReferenceSample", fields, 1, 9))
        self.assertEqual(got["delta_d"], math.inf)
        self.assertEqual(math.copysign(1.0, got["delta_d_dot"]), -1.0)
        self.assertEqual(got["delta_d_ddot"], 5e-324)

    def test_a_damaged_frame_is_refused(self) -> None:
        frame = bytearray(sbw_wire.encode("ActuatorCommand", dict(torque=1.0, mode=0, answers=1), 2, 5))
        for i in range(len(frame)):
            bad = bytearray(frame)
            bad[i] ^= 0x10
            with self.assertRaises(ValueError, msg=f"byte {i}"):
                sbw_wire.decode(bytes(bad))
        with self.assertRaises(ValueError):
            sbw_wire.decode(bytes(frame[:20]))
        with self.assertRaises(ValueError):
            sbw_wire.decode(bytes(frame) + b"\x00")

    def test_varints_are_bounded(self) -> None:
        out = bytearray()
        sbw_wire.put_varint(out, 2**32 - 1)
        self.assertEqual(sbw_wire.get_varint(bytes(out), 0, 32), (2**32 - 1, 5))
        out = bytearray()
        sbw_wire.put_varint(out, 2**32)
        with self.assertRaises(ValueError):
            sbw_wire.get_varint(bytes(out), 0, 32)
        with self.assertRaises(ValueError):
            sbw_wire.get_varint(b"\x80\x80", 0, 64)


class Columns(unittest.TestCase):
    """The column batches of a recording, read back as rows."""

    @staticmethod
    def column(name, kind, values, present=b"", labels=()):
        import struct
        from types import SimpleNamespace
        if kind == "F64":
            words = [struct.unpack("<Q", struct.pack("<d", v))[0] for v in values]
        else:
            words, prev = [], 0
            for v in values:
                words.append((v - prev) & recording.MASK)
                prev = v
        return SimpleNamespace(name=name, kind=recording.KINDS.index(kind), present=present,
                               data=recording.split_values(words), labels=list(labels))

    def test_rows_of_a_batch(self) -> None:
        from types import SimpleNamespace
        c = self.column
        batch = SimpleNamespace(rows=3, columns=[
            c("header.sequence", "UINT", [2**32 - 1, 0, 1]),
            c("steering_angle", "F64", [0.1, float("nan"), -float("inf")]),
            c("motor_angle", "F64", [1.5], present=b"\x00\x01\x00"),
            c("status", "ENUM", [0, 2, 1], labels=["Ok", "Degraded", "Fault"]),
            c("theta.0", "F64", [1.0, 2.0, 3.0]),
            c("theta.1", "F64", [4.0, 5.0, 6.0]),
            c("offset", "INT", [-5, 3, -(2**63)]),
        ])
        rows = list(recording.rows(batch))
        self.assertEqual([r["header"]["sequence"] for r in rows], [2**32 - 1, 0, 1])
        self.assertEqual(rows[0]["steering_angle"], 0.1)
        self.assertTrue(math.isnan(rows[1]["steering_angle"]))
        self.assertEqual(rows[2]["steering_angle"], -math.inf)
        self.assertEqual([r["motor_angle"] for r in rows], [None, 1.5, None])
        self.assertEqual([r["status"] for r in rows], ["Ok", "Fault", "Degraded"])
        self.assertEqual(rows[2]["theta"], [3.0, 6.0])
        self.assertEqual([r["offset"] for r in rows], [-5, 3, -(2**63)])

    def test_byte_stream_split(self) -> None:
        data = recording.split_values([0x0102030405060708, 0x1112131415161718])
        self.assertEqual(data[:2], bytes([0x08, 0x18]))
        self.assertEqual(recording.unsplit_values(data), [0x0102030405060708, 0x1112131415161718])
        with self.assertRaises(ValueError):
            recording.unsplit_values(b"1234567")

    def test_a_damaged_batch_is_refused(self) -> None:
        from types import SimpleNamespace
        batch = SimpleNamespace(rows=2, columns=[self.column("x", "F64", [1.0])])
        with self.assertRaises(ValueError):
            list(recording.rows(batch))


if __name__ == "__main__":
    unittest.main()
