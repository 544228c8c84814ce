#!/usr/bin/env python3
"""Prints the changepoints a lifelong run publishes, with real rclpy (ROS 2 Jazzy).

    python3 echo_changepoints.py --ns /jbw_colour_swap/seed1 [--detected-only] [--count N]

Needs lifelong_msgs built with colcon and sourced (scripts/ros_venv.sh does both). The topic is
<ns>/changepoint, type lifelong_msgs/msg/Changepoint, QoS reliable keep-last 10 (rclpy's
default), which the run's publisher offers.
"""
import argparse
import sys
import time

import rclpy
from rclpy.node import Node

from lifelong_msgs.msg import Changepoint


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ns", required=True, help="the run's namespace, e.g. /jbw_colour_swap/seed1")
    parser.add_argument("--detected-only", action="store_true", help="only declared changes")
    parser.add_argument("--count", type=int, default=0, help="exit after this many (0: run until Ctrl-C)")
    parser.add_argument("--timeout", type=float, default=0.0, help="exit with status 1 after this many seconds")
    args = parser.parse_args()

    rclpy.init()
    node = Node("echo_changepoints", namespace=args.ns)
    seen = 0

    def on_changepoint(msg):
        nonlocal seen
        if args.detected_only and not msg.detected:
            return
        seen += 1
        flag = "CHANGE" if msg.detected else ""
        print(f"step {msg.step:>9}  {msg.detector:<12} {msg.component:<28} "
              f"score {msg.score:>9.2f} / {msg.threshold:<6} {flag}", flush=True)

    node.create_subscription(Changepoint, "changepoint", on_changepoint, 10)
    node.get_logger().info(f"echoing {args.ns}/changepoint")
    start = time.monotonic()
    try:
        while rclpy.ok() and (args.count == 0 or seen < args.count):
            rclpy.spin_once(node, timeout_sec=0.1)
            if args.timeout and time.monotonic() - start > args.timeout:
                print(f"timeout: {seen} changepoint(s) in {args.timeout} s", file=sys.stderr)
                return 1
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
