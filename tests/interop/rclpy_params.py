"""A live setting of a running node, turned as `ros2 param` turns it, from real rclpy (Fast DDS).

Lists the node's parameters, reads one, asks for a value out of range (it must be refused with
its reason), then for a good one (it must be taken and read back).

    usage: rclpy_params.py NS NODE NAME GOOD BAD [--timeout S]
"""

import argparse
import sys
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters


def call(node, client, request, deadline):
    """The service's answer, asking again while none comes (a lost first request, a slow peer)."""
    while time.monotonic() < deadline:
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
        if future.done() and future.result() is not None:
            return future.result()
        client.remove_pending_request(future)
    raise TimeoutError(f"no answer from {client.srv_name}")


def set_request(name, value):
    request = SetParameters.Request()
    request.parameters = [
        Parameter(
            name=name,
            value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
        )
    ]
    return request


def main():
    p = argparse.ArgumentParser()
    p.add_argument("ns")
    p.add_argument("node")
    p.add_argument("name")
    p.add_argument("good", type=float)
    p.add_argument("bad", type=float)
    p.add_argument("--timeout", type=float, default=90.0)
    a = p.parse_args()
    target = f"{a.ns.rstrip('/')}/{a.node}"
    deadline = time.monotonic() + a.timeout

    rclpy.init()
    node = rclpy.create_node("params_peer")
    clients = {
        "list": node.create_client(ListParameters, f"{target}/list_parameters"),
        "get": node.create_client(GetParameters, f"{target}/get_parameters"),
        "set": node.create_client(SetParameters, f"{target}/set_parameters"),
    }
    try:
        for c in clients.values():
            while not c.wait_for_service(timeout_sec=1.0):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no service {c.srv_name}")
        names = call(node, clients["list"], ListParameters.Request(), deadline).result.names
        if a.name not in names:
            print(f"FAIL {target} lists {names}, not {a.name}")
            return 1
        get = GetParameters.Request(names=[a.name])
        before = call(node, clients["get"], get, deadline).values[0].double_value

        refused = call(node, clients["set"], set_request(a.name, a.bad), deadline).results[0]
        if refused.successful:
            print(f"FAIL {a.name} = {a.bad} was taken")
            return 1
        taken = call(node, clients["set"], set_request(a.name, a.good), deadline).results[0]
        if not taken.successful:
            print(f"FAIL {a.name} = {a.good} refused: {taken.reason}")
            return 1
        after = call(node, clients["get"], get, deadline).values[0].double_value
        if after != a.good:
            print(f"FAIL {a.name} reads {after} after it was set to {a.good}")
            return 1
        print(
            f"ok {target}: {len(names)} parameters; {a.name} {before} -> {after}; "
            f"{a.bad} refused: {refused.reason}"
        )
        return 0
    except TimeoutError as e:
        print(f"FAIL {e}")
        return 1
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
