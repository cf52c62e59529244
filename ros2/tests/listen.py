#!/usr/bin/env python3
"""A ROS 2 /diagnostics subscriber on Eclipse Cyclone DDS (the DDS implementation ROS 2 ships by
default), through its Python binding `cyclonedds`: it declares ROS 2's `diagnostic_msgs/msg/
DiagnosticArray` as the middleware puts it on the wire (type `diagnostic_msgs::msg::dds_::
DiagnosticArray_`, DDS topic `rt/diagnostics`, CDR) and subscribes with the QoS ROS 2's
diagnostic aggregator requests (reliable, volatile, keep-last 1000).

    listen.py --domain N [--topic rt/diagnostics] [--loopback] [--timeout S] [--until-stale]

Prints one JSON object a line per sample received: {"sec", "nanosec", "status": [{"level",
"name", "message", "hardware_id", "values": {key: value}}]}; "matched" on stderr when a writer
matched. `--loopback`: Cyclone on 127.0.0.1 only, no multicast, its peers found by unicast
discovery on this host (CYCLONEDDS_URI, unless already set). `--until-stale`: exit 0 at the first
sample whose statuses are all STALE (3) after one that is not (a bridge waiting for its first
observation is STALE too). Exit 3 on timeout."""
import argparse
import json
import os
import sys
import time
from dataclasses import dataclass

LOOPBACK = (
    '<CycloneDDS><Domain Id="any">'
    '<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
    '<AllowMulticast>false</AllowMulticast></General>'
    '<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>'
    '<Peers><Peer Address="127.0.0.1"/></Peers></Discovery>'
    '</Domain></CycloneDDS>'
)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--topic", default="rt/diagnostics")
    ap.add_argument("--loopback", action="store_true")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--until-stale", action="store_true")
    args = ap.parse_args()
    if args.loopback and "CYCLONEDDS_URI" not in os.environ:
        os.environ["CYCLONEDDS_URI"] = LOOPBACK

    # Imported after CYCLONEDDS_URI is set: the library reads it when the domain is created.
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import byte, int32, sequence, uint32
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    @dataclass
    class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: int32
        nanosec: uint32

    @dataclass
    class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
        stamp: Time
        frame_id: str

    @dataclass
    class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
        key: str
        value: str

    @dataclass
    class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
        level: byte
        name: str
        message: str
        hardware_id: str
        values: sequence[KeyValue]

    @dataclass
    class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
        header: Header
        status: sequence[DiagnosticStatus]

    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(1000),
        # ROS 2 writes XCDR1 (plain CDR); accept it.
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    dp = DomainParticipant(args.domain)
    reader = DataReader(dp, Topic(dp, args.topic, DiagnosticArray), qos=qos)
    deadline = time.monotonic() + args.timeout
    matched = False
    data = False
    while time.monotonic() < deadline:
        if not matched and reader.get_subscription_matched_status().current_count > 0:
            matched = True
            print("matched", file=sys.stderr, flush=True)
        samples = reader.take(N=256)
        for s in samples:
            if not isinstance(s, DiagnosticArray):
                continue  # an invalid sample (a writer's disposal), not data
            out = {
                "sec": s.header.stamp.sec,
                "nanosec": s.header.stamp.nanosec,
                "status": [
                    {
                        "level": int(x.level) if not isinstance(x.level, (bytes, bytearray)) else x.level[0],
                        "name": x.name,
                        "message": x.message,
                        "hardware_id": x.hardware_id,
                        "values": {kv.key: kv.value for kv in x.values},
                    }
                    for x in s.status
                ],
            }
            print(json.dumps(out), flush=True)
            is_stale = bool(out["status"]) and all(x["level"] == 3 for x in out["status"])
            if args.until_stale and is_stale and data:
                return 0
            data = data or not is_stale
        if not samples:
            time.sleep(0.002)
    print(f"timeout after {args.timeout} s", file=sys.stderr, flush=True)
    return 3


if __name__ == "__main__":
    sys.exit(main())
