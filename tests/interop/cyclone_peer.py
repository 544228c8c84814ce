#!/usr/bin/env python3
"""A second, independent DDS implementation (Eclipse Cyclone DDS) talking to a lifelong run.

It speaks the ROS 2 wire conventions directly: topic rt/<ns>/<name>, type
lifelong_msgs::msg::dds_::<Type>_, plain (final) CDR structs in .msg field order.

    cyclone_peer.py echo-changepoints --ns NS [--detected-only] [--component C] --count N --timeout S
    cyclone_peer.py echo-shifts --ns NS --count N --timeout S
    cyclone_peer.py inject --ns NS --kind gw_swap [--duration N] --id ID --timeout S
    cyclone_peer.py flood --ns NS --count N [--duration N] --id ID --timeout S
        (N commands ID-0 .. ID-N-1 within about a second, then waits for N answers)
    cyclone_peer.py forge --ns NS --id ID --timeout S
        (a stranger: every 20 ms, an "accepted" answer to ID, progress and a detected changepoint
        at step 2^64-1, on the run's topics, for S seconds; the run must believe none of it)

Loopback only: CYCLONEDDS_URI is set here (interface lo, multicast off, peer 127.0.0.1) unless
the caller set one. The domain comes from ROS_DOMAIN_ID (Cyclone does not read it by itself).
"""
import argparse
import math
import os
import sys
import time
from dataclasses import dataclass

os.environ.setdefault(
    "CYCLONEDDS_URI",
    "<CycloneDDS><Domain Id='any'><General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><Peers><Peer address='127.0.0.1'/>"
    "</Peers><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>"
    "</Discovery></Domain></CycloneDDS>",
)

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.annotations import final  # noqa: E402
from cyclonedds.idl.types import float64, int32, sequence, uint32, uint64  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


@final
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@final
@dataclass
class ShiftSpec(IdlStruct, typename="lifelong_msgs::msg::dds_::ShiftSpec_"):
    kind: str
    rotation_degrees: int32
    cart_mass: float64
    pole_half_length: float64
    force_mag: float64


@final
@dataclass
class ShiftEvent(IdlStruct, typename="lifelong_msgs::msg::dds_::ShiftEvent_"):
    stamp: Time
    step: uint64
    name: str
    shift: ShiftSpec
    intensity: float64
    source: str
    request_id: str


@final
@dataclass
class ShiftCommand(IdlStruct, typename="lifelong_msgs::msg::dds_::ShiftCommand_"):
    request_id: str
    world: str
    shift: ShiftSpec
    at_step: uint64
    duration_steps: uint64


@final
@dataclass
class CommandResult(IdlStruct, typename="lifelong_msgs::msg::dds_::CommandResult_"):
    request_id: str
    accepted: bool
    effective_step: uint64
    reason: str


@final
@dataclass
class Changepoint(IdlStruct, typename="lifelong_msgs::msg::dds_::Changepoint_"):
    stamp: Time
    step: uint64
    detector: str
    component: str
    score: float64
    threshold: float64
    detected: bool


@final
@dataclass
class Metric(IdlStruct, typename="lifelong_msgs::msg::dds_::Metric_"):
    name: str
    value: float64


@final
@dataclass
class Progress(IdlStruct, typename="lifelong_msgs::msg::dds_::Progress_"):
    stamp: Time
    run: str
    node: str
    step: uint64
    metrics: sequence[Metric]


SIGNAL = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
CONTROL = Qos(
    Policy.Reliability.Reliable(duration(seconds=1)),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1024),
)


def dds_topic(ns, name):
    return "rt" + ns.rstrip("/") + "/" + name


def valid(samples):
    # take() also returns InvalidSample entries when a writer leaves.
    return [s for s in samples if isinstance(s, (Changepoint, ShiftEvent, CommandResult))]


def echo(dp, ns, name, cls, args, fmt):
    reader = DataReader(dp, Topic(dp, dds_topic(ns, name), cls), qos=SIGNAL)
    print(f"cyclone: echoing {dds_topic(ns, name)}", file=sys.stderr, flush=True)
    seen, deadline = 0, time.monotonic() + args.timeout
    while time.monotonic() < deadline:
        for s in valid(reader.take(N=64)):
            line = fmt(s)
            if line:
                print(line, flush=True)
                seen += 1
                if seen >= args.count:
                    return 0
        time.sleep(0.02)
    print(f"cyclone: timeout with {seen} of {args.count}", file=sys.stderr)
    return 1


def flood(results, writer, spec, args):
    # Each answer counts once, by id; the writer paces itself to about `count` a second.
    ids = [f"{args.id}-{i}" for i in range(args.count)]
    answered, accepted = set(), 0
    start = time.monotonic()
    deadline = start + args.timeout

    def drain():
        nonlocal accepted
        for r in valid(results.take(N=256)):
            if r.request_id in ids_set and r.request_id not in answered:
                answered.add(r.request_id)
                accepted += r.accepted

    ids_set = set(ids)
    for i, request_id in enumerate(ids):
        writer.write(ShiftCommand(request_id=request_id, world="", shift=spec, at_step=args.at,
                                  duration_steps=args.duration))
        drain()
        ahead = start + (i + 1) / args.count - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
    sent = time.monotonic() - start
    print(f"cyclone: sent {args.count} commands in {sent:.2f} s", file=sys.stderr, flush=True)
    while len(answered) < args.count and time.monotonic() < deadline:
        drain()
        time.sleep(0.002)
    print(f"cyclone flood: {len(answered)} of {args.count} answered, {accepted} accepted", flush=True)
    return 0 if len(answered) == args.count else 1


def forge(dp, args):
    """Writes what the run's scheduler, env and curiosity node would, as a stranger."""
    signal_writer = Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                        Policy.Durability.TransientLocal, Policy.History.KeepLast(64))
    results = DataWriter(dp, Topic(dp, dds_topic(args.ns, "shift/result"), CommandResult), qos=CONTROL)
    progress = DataWriter(dp, Topic(dp, dds_topic(args.ns, "progress"), Progress), qos=signal_writer)
    changepoints = DataWriter(dp, Topic(dp, dds_topic(args.ns, "changepoint"), Changepoint),
                              qos=signal_writer)
    never = 2**64 - 1
    sent, deadline = 0, time.monotonic() + args.timeout
    while time.monotonic() < deadline:
        results.write(CommandResult(request_id=args.id, accepted=True, effective_step=424242, reason=""))
        progress.write(Progress(stamp=Time(sec=0, nanosec=0), run=args.ns, node="env", step=never,
                                metrics=[Metric(name="rollout/reward_mean", value=1e9)]))
        changepoints.write(Changepoint(stamp=Time(sec=0, nanosec=0), step=never, detector="forged",
                                       component="forged", score=1e9, threshold=0.0, detected=True))
        sent += 3
        time.sleep(0.02)
    print(f"cyclone forger: wrote {sent} forged messages", flush=True)
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=["echo-changepoints", "echo-shifts", "inject", "flood", "forge"])
    p.add_argument("--ns", required=True)
    p.add_argument("--count", type=int, default=1)
    p.add_argument("--timeout", type=float, default=30.0)
    p.add_argument("--detected-only", action="store_true")
    p.add_argument("--component", help="only changepoints of this signal (e.g. icm/forward_error)")
    p.add_argument("--kind", default="gw_swap")
    p.add_argument("--degrees", type=int, default=180)
    p.add_argument("--at", type=int, default=0)
    p.add_argument("--duration", type=int, default=0)
    p.add_argument("--id", default=f"cyclone-{os.getpid()}")
    args = p.parse_args()
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))

    if args.mode == "echo-changepoints":
        return echo(dp, args.ns, "changepoint", Changepoint, args, lambda m: (
            None if (args.detected_only and not m.detected)
            or (args.component and m.component != args.component) else
            f"cyclone changepoint step {m.step} {m.component} score {m.score:.2f} detected {m.detected}"))
    if args.mode == "echo-shifts":
        return echo(dp, args.ns, "shift/events", ShiftEvent, args, lambda m: (
            f"cyclone shift step {m.step} {m.name} {m.shift.kind} intensity {m.intensity} {m.source} {m.request_id}"))

    if args.mode == "forge":
        return forge(dp, args)

    results = DataReader(dp, Topic(dp, dds_topic(args.ns, "shift/result"), CommandResult), qos=CONTROL)
    # A flood keeps every command until the scheduler has it (keep-last would drop the oldest).
    flood_qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                    Policy.Durability.TransientLocal, Policy.History.KeepAll)
    writer = DataWriter(dp, Topic(dp, dds_topic(args.ns, "shift/inject"), ShiftCommand),
                        qos=flood_qos if args.mode == "flood" else CONTROL)
    spec = ShiftSpec(kind=args.kind, rotation_degrees=args.degrees, cart_mass=math.nan,
                     pole_half_length=math.nan, force_mag=math.nan)
    # The scheduler's reader is volatile: write once the writer has matched it.
    deadline = time.monotonic() + args.timeout
    while writer.get_publication_matched_status().current_count == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    if args.mode == "flood":
        return flood(results, writer, spec, args)
    command = ShiftCommand(request_id=args.id, world="", shift=spec, at_step=args.at,
                           duration_steps=args.duration)
    writer.write(command)
    print(f"cyclone: sent {args.id}", file=sys.stderr, flush=True)
    # Sent again every 2 s until answered, as lifelong's own clients do (the scheduler takes a
    # copy once and answers it as it answered the first).
    last_sent = time.monotonic()
    while time.monotonic() < deadline:
        if time.monotonic() - last_sent >= 2.0:
            writer.write(command)
            last_sent = time.monotonic()
        for r in valid(results.take(N=64)):
            if r.request_id == args.id:
                verdict = f"accepted at step {r.effective_step}" if r.accepted else f"rejected: {r.reason}"
                print(f"cyclone {args.id}: {verdict}", flush=True)
                return 0 if r.accepted else 2
        time.sleep(0.02)
    print(f"cyclone {args.id}: no answer", flush=True)
    return 1


if __name__ == "__main__":
    sys.exit(main())
