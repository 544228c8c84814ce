"""A run's MCAP recording, read by the `mcap` package with `mcap-ros2-support` (Foxglove's own
readers): ROS 2's profile, a ros2msg schema and cdr messages on every channel, and every
changepoint the curiosity node evaluated, as `detector_signals.csv` and `changepoints.csv` list
them, decoded from the file.

With --forged-absent it checks instead that nothing a stranger forged on the run's topics
(cyclone_peer.py forge: step 2^64-1, detector "forged", an accepted answer to forged-1) is in
the recording, and that the run's own progress is.

    usage: read_mcap.py RUN_DIR [--forged-absent]
"""

import csv
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


NEVER = 2**64 - 1


def forged_absent(run):
    forged, topics = [], {}
    with open(run / "ros.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if schema.name in ("lifelong_msgs/msg/Progress", "lifelong_msgs/msg/Changepoint"):
                if decoded.step == NEVER or getattr(decoded, "detector", "") == "forged":
                    forged.append((channel.topic, decoded.step))
            if schema.name == "lifelong_msgs/msg/CommandResult" and decoded.request_id == "forged-1":
                if decoded.accepted:
                    forged.append((channel.topic, decoded.request_id))
    progress = sum(n for t, n in topics.items() if t.endswith("/progress"))
    if forged or progress == 0:
        print(f"FAIL ros.mcap: {len(forged)} forged messages (e.g. {forged[:3]}), {progress} progress")
        return 1
    print(f"ok   ros.mcap: no forged message; {progress} of the run's progress messages")
    return 0


def main():
    run = Path(sys.argv[1])
    if sys.argv[2:] == ["--forged-absent"]:
        return forged_absent(run)
    path = run / "ros.mcap"
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        if header.profile != "ros2":
            print(f"FAIL {path}: profile {header.profile!r}, expected 'ros2'")
            return 1
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            if channel.message_encoding != "cdr" or schema.encoding != "ros2msg":
                print(f"FAIL {channel.topic}: {channel.message_encoding} / {schema.encoding}")
                return 1
        evaluated, detected, topics = [], [], {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if schema.name == "lifelong_msgs/msg/Changepoint":
                row = (decoded.step, decoded.component)
                evaluated.append(row)
                if decoded.detected:
                    detected.append(row)

    def rows(name):
        with open(run / name) as f:
            return [(int(r["step"]), r["component"]) for r in csv.DictReader(f)]

    want_evaluated, want_detected = rows("detector_signals.csv"), rows("changepoints.csv")
    if sorted(evaluated) != sorted(want_evaluated):
        missing = set(want_evaluated) - set(evaluated)
        print(
            f"FAIL {path}: {len(evaluated)} changepoint evaluations, detector_signals.csv has "
            f"{len(want_evaluated)} (missing e.g. {sorted(missing)[:3]})"
        )
        return 1
    if sorted(detected) != sorted(want_detected):
        print(f"FAIL {path}: {len(detected)} detections, changepoints.csv has {len(want_detected)}")
        return 1
    counts = ", ".join(f"{t} {n}" for t, n in sorted(topics.items()))
    print(
        f"ok   ros.mcap: {len(evaluated)} evaluations and {len(detected)} detections equal to the "
        f"CSVs; {counts}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
