#!/usr/bin/env python3
"""Injects a shift into a running lifelong run with real rclpy, and prints the answer.

    python3 inject_shift.py --ns /jbw_colour_swap/seed1 rotation --degrees 180 [--at STEP] [--duration N]
    python3 inject_shift.py --ns /cartpole_stationary/seed1 cartpole_params --force-mag -10

Publishes lifelong_msgs/ShiftCommand on <ns>/shift/inject and waits for the CommandResult with
the same request_id on <ns>/shift/result. Exit status: 0 accepted, 2 rejected, 1 no answer.
The scheduler reads commands reliable + volatile, so any reliable publisher matches it, ROS's
default profile included (`--volatile` publishes with it); like `ros2 topic pub`, this script
waits for the scheduler's subscription before it publishes, and sends the command again every 2 s
until the answer comes (the scheduler takes copies once). Results are reliable +
transient-local (keep-last 1024), and so is this script's reader of them: while other clients'
answers stream in (a burst of 1,000), a shallower one can drop this command's answer.
"""
import argparse
import math
import os
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from lifelong_msgs.msg import CommandResult, ShiftCommand, ShiftSpec

RESEND_EVERY = 2.0

CONTROL_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1024,
)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ns", required=True, help="the run's namespace")
    parser.add_argument("kind", choices=["reward_inversion", "rotation", "colour_swap", "gw_swap", "cartpole_params"])
    parser.add_argument("--degrees", type=int, default=180, help="rotation: a multiple of 90")
    parser.add_argument("--cart-mass", type=float, default=math.nan)
    parser.add_argument("--pole-half-length", type=float, default=math.nan)
    parser.add_argument("--force-mag", type=float, default=math.nan)
    parser.add_argument("--at", type=int, default=0, help="environment step (0: as soon as possible)")
    parser.add_argument("--duration", type=int, default=0, help="steps it stays applied (0: for good)")
    parser.add_argument("--world", default="", help="the world the run must have (empty: any)")
    parser.add_argument("--id", default=f"rclpy-{os.getpid()}-{time.time_ns() % 10**9}")
    parser.add_argument("--timeout", type=float, default=20.0)
    parser.add_argument("--volatile", action="store_true",
                        help="publish with ROS's default profile (reliable, volatile, depth 10)")
    args = parser.parse_args()

    rclpy.init()
    node = Node("inject_shift", namespace=args.ns)
    answer = []

    def on_result(msg):
        if msg.request_id == args.id:
            answer.append(msg)

    node.create_subscription(CommandResult, "shift/result", on_result, CONTROL_QOS)
    publisher = node.create_publisher(ShiftCommand, "shift/inject", 10 if args.volatile else CONTROL_QOS)
    command = ShiftCommand(
        request_id=args.id,
        world=args.world,
        shift=ShiftSpec(
            kind=args.kind,
            rotation_degrees=args.degrees,
            cart_mass=args.cart_mass,
            pole_half_length=args.pole_half_length,
            force_mag=args.force_mag,
        ),
        at_step=args.at,
        duration_steps=args.duration,
    )
    deadline = time.monotonic() + args.timeout
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    publisher.publish(command)
    print(f"sent {args.id} to {args.ns}/shift/inject", file=sys.stderr, flush=True)
    # Sent again every RESEND_EVERY seconds until the answer comes: a command written while the
    # scheduler's reader is still matching this publisher can be lost, and the scheduler takes
    # a copy of a command once, answering every copy as it answered the first.
    last_sent = time.monotonic()
    try:
        while not answer and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            if not answer and time.monotonic() - last_sent >= RESEND_EVERY:
                publisher.publish(command)
                last_sent = time.monotonic()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if not answer:
        print(f"{args.id}: no answer within {args.timeout} s", flush=True)
        return 1
    result = answer[0]
    if result.accepted:
        print(f"{args.id}: accepted, takes effect at step {result.effective_step}", flush=True)
        return 0
    print(f"{args.id}: rejected: {result.reason}", flush=True)
    return 2


if __name__ == "__main__":
    sys.exit(main())
