#!/usr/bin/python3
"""Round-trips deltamap LCM types in the generated Python code (no lcm module needed) and
cross-checks them against the C++ encodings written by lcmtypes_write_samples.

usage: python_roundtrip_test.py <generated-python-dir> <samples-dir>
"""
import os
import sys
import unittest
import zlib

PYTHON_DIR, SAMPLES_DIR = sys.argv[1], sys.argv[2]
sys.path.insert(0, PYTHON_DIR)

import deltamap  # noqa: E402


def read_sample(name):
    with open(os.path.join(SAMPLES_DIR, name + ".bin"), "rb") as f:
        return f.read()


def as_int32(value):
    """An unsigned 32-bit value (zlib.crc32) as the int32 LCM stores."""
    return value - (1 << 32) if value >= (1 << 31) else value


def make_header(sender_id, seq):
    h = deltamap.header_t()
    h.schema_version = deltamap.header_t.SCHEMA_VERSION
    h.sender_id = sender_id
    h.seq = seq
    h.stamp_us = 1234567890123 + seq
    return h


class PythonRoundTripTest(unittest.TestCase):
    def test_every_cpp_sample_decodes_and_reencodes_identically(self):
        names = sorted(f[:-4] for f in os.listdir(SAMPLES_DIR) if f.endswith(".bin"))
        self.assertEqual(len(names), 14)
        for name in names:
            data = read_sample(name)
            msg = getattr(deltamap, name).decode(data)
            self.assertEqual(msg.encode(), data, name)
            self.assertEqual(msg.header.schema_version, deltamap.header_t.SCHEMA_VERSION)

    def test_pose_built_in_python_matches_cpp_bytes(self):
        m = deltamap.pose_t()
        m.header = make_header(3, 100)
        m.x_m, m.y_m, m.theta_rad = 10.5, -4.25, -3.0
        m.match_quality = 0.875
        m.tracking_state = deltamap.pose_t.TRACKING_OK
        self.assertEqual(m.encode(), read_sample("pose_t"))

    def test_zlib_tile_batch_round_trips(self):
        raw = bytes([0x55] * 256) + bytes(range(256)) * 4  # 32x32 cells: all free, ramp
        packed = zlib.compress(raw)
        m = deltamap.map_tiles_t()
        m.header = make_header(1, 5)
        g = m.geometry
        g.origin_x_m, g.origin_y_m, g.origin_yaw_rad, g.resolution_m = 0.0, 0.0, 0.0, 0.05
        g.width_cells, g.height_cells = 64, 64
        m.tracking_state = deltamap.map_tiles_t.TRACKING_OK
        m.match_quality = 0.5
        m.tile_count = 2
        m.tile_x, m.tile_y = [0, 1], [1, 1]
        m.width_cells, m.height_cells = [32, 32], [32, 32]
        m.version, m.raw_crc32 = [3, 4], [as_int32(zlib.crc32(raw))] * 2
        m.encoding = [deltamap.map_tiles_t.ENCODING_ZLIB] * 2
        m.payload_size = [len(packed)] * 2
        m.payload_bytes = 2 * len(packed)
        m.payload = packed + packed
        data = m.encode()
        self.assertLessEqual(len(data), deltamap.map_tiles_t.MAX_ENCODED_BYTES)
        out = deltamap.map_tiles_t.decode(data)
        self.assertEqual(list(out.tile_x), [0, 1])
        self.assertEqual(list(out.version), [3, 4])
        self.assertEqual(out.tracking_state, deltamap.map_tiles_t.TRACKING_OK)
        self.assertEqual(out.match_quality, 0.5)
        first = out.payload[: out.payload_size[0]]
        self.assertEqual(zlib.decompress(first), raw)
        self.assertEqual(as_int32(zlib.crc32(raw)), out.raw_crc32[0])

    def test_laser_scan_round_trips(self):
        m = deltamap.laser_scan_t()
        m.header = make_header(2, 8)
        m.angle_min_rad, m.angle_increment_rad = -0.5, 0.25
        m.range_min_m, m.range_max_m = 0.0, 8.0
        m.beam_count = 5
        m.ranges_m = [0.5, 1.0, 1.5, 2.0, 8.0]
        m.flags = [0, 0, 2, 0, 4]
        out = deltamap.laser_scan_t.decode(m.encode())
        self.assertEqual(list(out.ranges_m), m.ranges_m)
        self.assertEqual(list(out.flags), m.flags)
        self.assertEqual(out.header.seq, 8)

    def test_wrong_type_is_refused(self):
        with self.assertRaises(ValueError):
            deltamap.odometry_t.decode(read_sample("pose_t"))


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]], verbosity=2)
