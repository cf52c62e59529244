#!/usr/bin/env python3
"""A robot's observations on ROS 2, from Eclipse Cyclone DDS's Python binding: each line's `obs` of
a `gnrel trace` as a `std_msgs/msg/Float64MultiArray` (DDS type `std_msgs::msg::dds_::
Float64MultiArray_`, CDR) on the ROS 2 topic /gnrel/observation (`rt/gnrel/observation`), with
ROS 2's default QoS (reliable, volatile, keep-last 10), for `gnrel-ros2 live`.

    observe.py --domain N --trace FILE [--rate HZ] [--loopback] [--timeout S]

Waits until a reader matched (then half a second, for the reader to know this writer too: DDS
discovery has no handshake), publishes every line at --rate, and exits 0; 3 when no reader
matched within --timeout. `--loopback` as in listen.py."""
import argparse
import json
import os
import sys
import time
from dataclasses import dataclass

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from listen import LOOPBACK  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--trace", required=True)
    ap.add_argument("--topic", default="rt/gnrel/observation")
    ap.add_argument("--rate", type=float, default=400.0)
    ap.add_argument("--loopback", action="store_true")
    ap.add_argument("--timeout", type=float, default=30.0)
    args = ap.parse_args()
    if args.loopback and "CYCLONEDDS_URI" not in os.environ:
        os.environ["CYCLONEDDS_URI"] = LOOPBACK
    with open(args.trace) as f:
        rows = [json.loads(line)["obs"] for line in f if line.strip()]

    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import float64, sequence, uint32
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    @dataclass
    class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
        label: str
        size: uint32
        stride: uint32

    @dataclass
    class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
        dim: sequence[MultiArrayDimension]
        data_offset: uint32

    @dataclass
    class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
        layout: MultiArrayLayout
        data: sequence[float64]

    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    dp = DomainParticipant(args.domain)
    writer = DataWriter(dp, Topic(dp, args.topic, Float64MultiArray), qos=qos)
    deadline = time.monotonic() + args.timeout
    while writer.get_publication_matched_status().current_count == 0:
        if time.monotonic() > deadline:
            print(f"no reader of {args.topic} matched within {args.timeout} s", file=sys.stderr)
            return 3
        time.sleep(0.01)
    time.sleep(0.5)
    start = time.monotonic()
    for i, obs in enumerate(rows):
        due = start + i / args.rate
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
        dim = MultiArrayDimension(label="obs", size=len(obs), stride=len(obs))
        writer.write(Float64MultiArray(layout=MultiArrayLayout(dim=[dim], data_offset=0), data=obs))
    print(f"published {len(rows)} observations", file=sys.stderr)
    time.sleep(0.2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
