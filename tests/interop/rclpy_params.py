"""A live setting of a running node, turned as `ros2 param` turns it, from real rclpy (Fast DDS).

Lists the node's parameters, reads one's description (type, text and constraints, as `ros2 param
describe` shows them), asks for a value out of range (it must be refused with its reason), then
for a good one (it must be taken and read back).

    usage: rclpy_params.py NS NODE NAME GOOD BAD [--timeout S]
"""

import argparse
import sys
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters


def call(node, client, request, deadline):
    """The service's answer, asking again while none comes (a lost first request, a slow peer)."""
    while time.monotonic() < deadline:
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
        if future.done() and future.result() is not None:
            return future.result()
        client.remove_pending_request(future)
    raise TimeoutError(f"no answer from {client.srv_name}")


def wait_for_services(node, clients, until):
    """Seconds until every client's service was seen (each polled in turn), or None at `until`."""
    started = time.monotonic()
    seen = {}
    while len(seen) < len(clients):
        for name, c in clients.items():
            if name not in seen and c.service_is_ready():
                seen[name] = time.monotonic() - started
        if time.monotonic() > until:
            if seen:
                found = ", ".join(f"{n} after {t:.1f} s" for n, t in seen.items())
                print(f"  seen: {found}", file=sys.stderr)
            return None
        time.sleep(0.1)
    return max(seen.values())


def graph(node, ns):
    """What this peer sees of the ROS graph under `ns`, for a failure's message."""
    nodes = sorted(f"{n_ns.rstrip('/')}/{n}" for n, n_ns in node.get_node_names_and_namespaces())
    services = sorted(n for n, _ in node.get_service_names_and_types() if n.startswith(ns))
    return f"  nodes seen: {nodes}\n  services seen under {ns}: {services}"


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
    p.add_argument("--patience", type=float, default=8.0)
    a = p.parse_args()
    target = f"{a.ns.rstrip('/')}/{a.node}"
    deadline = time.monotonic() + a.timeout

    node, clients, found = None, None, None
    attempt = 0
    try:
        # A participant that has not seen all four services in `patience` seconds is replaced
        # by a new one, as a user runs `ros2 param list` again; what it saw is printed, so a
        # slow or partial discovery shows in the log instead of passing unseen.
        while found is None:
            attempt += 1
            if node is not None:
                node.destroy_node()
                rclpy.shutdown()
            rclpy.init()
            node = rclpy.create_node("params_peer")
            clients = {
                "list": node.create_client(ListParameters, f"{target}/list_parameters"),
                "get": node.create_client(GetParameters, f"{target}/get_parameters"),
                "set": node.create_client(SetParameters, f"{target}/set_parameters"),
                "describe": node.create_client(
                    DescribeParameters, f"{target}/describe_parameters"),
            }
            found = wait_for_services(node, clients, min(deadline, time.monotonic() + a.patience))
            if found is None:
                print(f"participant {attempt}: not all services in {a.patience:.0f} s\n"
                      f"{graph(node, a.ns)}", file=sys.stderr, flush=True)
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no services of {target} in {a.timeout:.0f} s")
        names = call(node, clients["list"], ListParameters.Request(), deadline).result.names
        if a.name not in names:
            print(f"FAIL {target} lists {names}, not {a.name}")
            return 1
        # What `ros2 param describe` shows: the node's description and constraints.
        described = call(node, clients["describe"],
                         DescribeParameters.Request(names=[a.name]), deadline).descriptors[0]
        if (described.type != ParameterType.PARAMETER_DOUBLE or not described.description
                or "a number" not in described.additional_constraints):
            print(f"FAIL {a.name} described as {described}")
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
            f"{a.bad} refused: {refused.reason}; constraints: "
            f"{described.additional_constraints} (services found after {found:.1f} s"
            f"{f' by participant {attempt}' if attempt > 1 else ''})"
        )
        return 0
    except TimeoutError as e:
        print(f"FAIL {e}")
        return 1
    finally:
        if node is not None:
            node.destroy_node()
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
