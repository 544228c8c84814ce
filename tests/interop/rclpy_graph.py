#!/usr/bin/env python3
"""Asks real rclpy's graph (what `ros2 node list` and `ros2 node info` show) about a live run:
its five nodes are listed in the run's namespace, and the env node is known to publish the
run's shift events. rclpy learns both from each participant's ros_discovery_info.
usage: rclpy_graph.py NAMESPACE. Exit 0 when both hold within 150 s.

The wait is long because in one CI run of 2026-12-20 (2 busy cores) the learner was still not
listed after 60 s while the other four were; the run outlives this check by far, so a longer
wait costs nothing when the nodes appear, and the failure line now says what was seen.
Why that learner was missing was not established."""
import sys
import time

import rclpy
from rclpy.node import Node

ns = sys.argv[1]
want = {"env", "actor", "learner", "curiosity", "shift_scheduler"}
rclpy.init()
node = Node("lifelong_graph_check")
start = time.monotonic()
found, topics = set(), []
while time.monotonic() - start < 150:
    rclpy.spin_once(node, timeout_sec=0.2)
    found = {n for n, n_ns in node.get_node_names_and_namespaces() if n_ns == ns and n in want}
    if found == want:
        topics = [t for t, _ in node.get_publisher_names_and_types_by_node("env", ns)]
        if f"{ns}/shift/events" in topics:
            break
print(f"nodes in {ns}: {sorted(found)}; env publishes: {sorted(topics)}; after {time.monotonic() - start:.1f} s")
if found != want:
    seen = sorted(f"{n_ns}/{n}" for n, n_ns in node.get_node_names_and_namespaces())
    print(f"every node rclpy saw: {seen}")
node.destroy_node()
rclpy.try_shutdown()
sys.exit(0 if found == want and f"{ns}/shift/events" in topics else 1)
