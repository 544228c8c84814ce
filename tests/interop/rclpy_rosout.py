#!/usr/bin/env python3
"""Reads /rosout (rcl_interfaces/Log) with real rclpy and waits for a line from a lifelong node
(usage: rclpy_rosout.py LOGGER TEXT): exit 0 once a line from LOGGER (ROS's logger name, e.g.
ns.seed1.env) contains TEXT."""
import sys
import time

import rclpy
from rcl_interfaces.msg import Log
from rclpy.node import Node

name, text = sys.argv[1], sys.argv[2]
rclpy.init()
node = Node("lifelong_rosout_check")
found = []


def on_log(m):
    if m.name == name and text in m.msg:
        found.append(f"[{m.name}] level {m.level}: {m.msg}")


node.create_subscription(Log, "/rosout", on_log, 100)
start = time.monotonic()
while not found and time.monotonic() - start < 60:
    rclpy.spin_once(node, timeout_sec=0.1)
node.destroy_node()
rclpy.try_shutdown()
print(found[0] if found else f"no /rosout line from {name} containing {text!r}")
sys.exit(0 if found else 1)
