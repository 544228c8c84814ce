#!/usr/bin/env python3
"""Round-trips every lifelong_msgs message between the Rust types and real rclpy (ROS 2 Jazzy).

Reads the JSON lines of `cargo run -p lifelong-msgs --example cdr_samples` (type, value, the
bytes Rust wrote), builds each value as rclpy's generated Python message, and checks:
  1. rclpy's serialize_message gives the Rust bytes, byte for byte outside alignment padding
     (Fast CDR leaves padding bytes uninitialised; Rust writes zeros there). Padding is located
     by walking the CDR layout from the type description, independently of the Rust code;
  2. rclpy's deserialize_message reads the Rust bytes back to the same value;
then writes rclpy's own bytes as JSON lines for `cdr_samples --check` (ROS -> Rust).

usage: msgs_roundtrip.py SAMPLES.jsonl RCLPY_OUT.jsonl
"""
import importlib
import json
import math
import sys

from rclpy.serialization import deserialize_message, serialize_message


def message_class(type_name):
    """'lifelong_msgs/msg/ShiftSpec' or 'builtin_interfaces/Time' -> the generated class."""
    parts = type_name.split("/")
    package, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f"{package}.msg"), name)


def build(cls, value):
    msg = cls()
    for field, ros_type in cls.get_fields_and_field_types().items():
        v = value[field]
        if ros_type.startswith("sequence<"):
            inner = ros_type[len("sequence<"):-1]
            if "/" in inner:
                setattr(msg, field, [build(message_class(inner), item) for item in v])
            else:
                setattr(msg, field, v)
        elif "/" in ros_type:
            setattr(msg, field, build(message_class(ros_type), v))
        elif ros_type in ("double", "float"):
            # JSON carries NaN ("leave unchanged" in ShiftSpec) as null.
            setattr(msg, field, math.nan if v is None else float(v))
        else:
            setattr(msg, field, v)
    return msg


PRIMITIVE_SIZES = {
    "boolean": 1, "octet": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
    "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8,
}


def padding(msg, offset=0, out=None):
    """Byte ranges of alignment padding in msg's plain CDR payload, from the CDR rules: each
    primitive aligned to its size, strings and sequences to 4 for their u32 length."""
    out = [] if out is None else out

    def align(offset, n):
        pad = (-offset) % n
        if pad:
            out.append((offset, offset + pad))
        return offset + pad

    for field, ros_type in msg.get_fields_and_field_types().items():
        v = getattr(msg, field)
        if ros_type.startswith("sequence<"):
            inner = ros_type[len("sequence<"):-1]
            offset = align(offset, 4) + 4
            if "/" in inner:
                for item in v:
                    offset = padding(item, offset, out)[1]
            elif len(v):
                size = PRIMITIVE_SIZES[inner]
                offset = align(offset, size) + size * len(v)
        elif "/" in ros_type:
            offset = padding(v, offset, out)[1]
        elif ros_type == "string":
            offset = align(offset, 4) + 4 + len(v.encode()) + 1
        else:
            size = PRIMITIVE_SIZES[ros_type]
            offset = align(offset, size) + size
    return out, offset


def same_outside_padding(msg, ours, rust):
    """Whether the two serialisations agree outside padding, and Rust's padding is all zero."""
    if len(ours) != len(rust) or ours[:4] != rust[:4]:
        return False
    gaps, end = padding(msg)
    if 4 + end != len(rust):
        return False
    in_gap = set()
    for a, b in gaps:
        in_gap.update(range(4 + a, 4 + b))
    for i, (x, y) in enumerate(zip(ours, rust)):
        if i in in_gap:
            if y != 0:
                return False
        elif x != y:
            return False
    return True


def to_plain(msg):
    out = {}
    for field, ros_type in msg.get_fields_and_field_types().items():
        v = getattr(msg, field)
        if ros_type.startswith("sequence<") and "/" in ros_type:
            out[field] = [to_plain(item) for item in v]
        elif ros_type.startswith("sequence<"):
            out[field] = list(v)
        elif "/" in ros_type:
            out[field] = to_plain(v)
        elif isinstance(v, float):
            out[field] = None if math.isnan(v) else v
        else:
            out[field] = v
    return out


def main():
    samples_path, out_path = sys.argv[1], sys.argv[2]
    failures = 0
    rows = []
    with open(samples_path) as f:
        samples = [json.loads(line) for line in f if line.strip()]
    for i, sample in enumerate(samples):
        cls = message_class(sample["type"])
        msg = build(cls, sample["value"])
        ours = serialize_message(msg)
        rust = bytes.fromhex(sample["cdr_hex"])
        label = f"#{i} {sample['type']}"
        equal = same_outside_padding(msg, ours, rust)
        if not equal:
            failures += 1
            print(f"FAIL {label}: bytes differ\n  rclpy {ours.hex()}\n  rust  {rust.hex()}")
        back = deserialize_message(rust, cls)
        if to_plain(back) != to_plain(msg):
            failures += 1
            print(f"FAIL {label}: Rust bytes decode to {to_plain(back)}, expected {to_plain(msg)}")
        if equal and to_plain(back) == to_plain(msg):
            pad = sum(b - a for a, b in padding(msg)[0])
            print(f"ok   {label}: {len(rust)} bytes, identical outside {pad} padding bytes; decoded by rclpy")
        rows.append({"type": sample["type"], "cdr_hex": ours.hex()})
    with open(out_path, "w") as f:
        for row in rows:
            f.write(json.dumps(row) + "\n")
    print(f"{len(samples) * 2 - failures} passed, {failures} failed")
    return 1 if failures or not samples else 0


if __name__ == "__main__":
    sys.exit(main())
