"""Tests of sbw_wire: golden vectors, the CRC, and what a receiver must refuse."""

import math
import os
import random
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import sbw_wire  # noqa: E402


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


if __name__ == "__main__":
    unittest.main()
