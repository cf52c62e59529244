#!/usr/bin/env python3
"""The firmware check's recorded observations of a shipped policy (`firmware/data/NAME.obs`):
the `obs` of each line of `gnrel trace` on stdin as f32 little-endian, written to the path given.

    target/release/gnrel [--robot FILE] trace --policy policies/NAME.gnrl --steps 32 --seed 0 \\
      | python3 tools/reports/firmware_obs.py firmware/data/NAME.obs
"""
import json
import struct
import sys

out = bytearray()
for line in sys.stdin:
    out += b"".join(struct.pack("<f", x) for x in json.loads(line)["obs"])
with open(sys.argv[1], "wb") as f:
    f.write(out)
