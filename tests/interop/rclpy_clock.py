#!/usr/bin/env python3
"""Reads /clock (rosgraph_msgs/Clock) from a lifelong run with real rclpy: sim time advances one
second per environment step, published every metrics interval (1000 steps by default).
Exit 0 after three increasing stamps that are multiples of 1000 s, with /clock of one type on the
ROS graph (every node's sim-time reader declares rosgraph_msgs/Clock too: patches/ros2-client),
so `ros2 topic echo /clock` takes it."""
import sys
import time

import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

rclpy.init()
node = Node("lifelong_clock_check")
seen = []
node.create_subscription(Clock, "/clock", lambda m: seen.append(m.clock.sec), 10)
start = time.monotonic()
while len(seen) < 3 and time.monotonic() - start < 60:
    rclpy.spin_once(node, timeout_sec=0.1)
types = dict(node.get_topic_names_and_types()).get("/clock", [])
node.destroy_node()
rclpy.try_shutdown()
print(f"/clock seconds: {seen[:3]}, types on the graph: {types}")
ok = len(seen) >= 3 and all(s % 1000 == 0 for s in seen[:3]) and seen[0] < seen[1] < seen[2]
ok = ok and types == ["rosgraph_msgs/msg/Clock"]
sys.exit(0 if ok else 1)
