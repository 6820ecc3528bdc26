"""Checks a recording (`soccer run --record FILE.mcap`) with the Python MCAP libraries, an
independent reader of the file, its schemas and its CDR:

    python3 .ci/python_mcap_check.py --mcap FILE.mcap --summary DIR/summary.json

* the file opens with `mcap.reader.make_reader`; its summary's statistics count as many
  messages and channels as summary.json's `recording` section, channel by channel;
* every message decodes with `mcap_ros2.decoder` from the schema in the file (ros2msg, CDR),
  and the messages of each topic are as many as the summary says, numbered 1, 2, ... (none
  dropped);
* decoded values are sane: each robot topic's `robot_id` is the topic's id, each message's
  log time is the publish time it carries (`stamp.publish_ns`, `t_ns`, `capture_ns`), the
  ground truth's team size is the summary's, camera frames are rgb8 with `height * step`
  bytes, the game's last score is the summary's;
* with `--control DIR/proc/control.json`: a control status for every tick control counted
  (nothing lost on the way, even before the recorder's queue);
* the `soccer` metadata names the run's prefix and team size, and the config is attached.

Exit code 0 if all hold; otherwise every failure, one line each, and 1.
"""

import argparse
import collections
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def publish_ns(topic, m):
    """The publish time a message of `topic` carries (the recorder's log time)."""
    if topic in ("soccer/vision/detections", "soccer/strategy/team_command") or topic.endswith("/command"):
        return m.stamp.publish_ns
    if topic == "soccer/sim/ground_truth":
        return m.capture_ns
    if topic == "soccer/camera/frame":
        return None  # the frame header's publish time is not in the Image
    if topic.endswith("/inputs"):
        return max([m.wake_ns] + list(m.clock_ns))
    return m.t_ns


def robot_id_of(topic):
    parts = topic.split("/")
    return int(parts[2]) if len(parts) == 4 and parts[1] == "robot" else None


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--mcap", required=True)
    p.add_argument("--summary", required=True)
    p.add_argument("--control", help="control's exit report: a status recorded per tick")
    a = p.parse_args()
    summary = json.load(open(a.summary))
    rec = summary["recording"]
    failures = []

    def check(ok, what):
        if not ok:
            failures.append(what)

    with open(a.mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        s = reader.get_summary()
        check(s is not None and s.statistics is not None, "the file has no summary statistics")
        if s is None or s.statistics is None:
            return report(failures)
        st = s.statistics
        by_id = {cid: c.topic for cid, c in s.channels.items()}
        check(sorted(by_id.values()) == sorted(rec["channels"]),
              f"channels {sorted(by_id.values())} against the summary's {sorted(rec['channels'])}")
        check(st.message_count == rec["messages"],
              f"statistics: {st.message_count} messages, the summary {rec['messages']}")
        check(st.channel_count == len(rec["channels"]),
              f"statistics: {st.channel_count} channels, the summary {len(rec['channels'])}")
        for cid, topic in by_id.items():
            n = st.channel_message_counts.get(cid, 0)
            check(n == rec["channels"].get(topic), f"{topic}: statistics {n}, the summary {rec['channels'].get(topic)}")
        for cid, c in s.channels.items():
            schema = s.schemas[c.schema_id]
            check(c.message_encoding == "cdr", f"{c.topic}: message encoding {c.message_encoding}")
            check(schema.encoding == "ros2msg", f"{c.topic}: schema encoding {schema.encoding}")
            want = "sensor_msgs/msg/Image" if c.topic == "soccer/camera/frame" else "soccer_msgs/msg/"
            check(schema.name.startswith(want), f"{c.topic}: schema {schema.name}")

        counts = collections.Counter()
        last_seq = {}
        last_game = None
        decode_errors = 0
        messages = reader.iter_messages(log_time_order=False)
        factory = DecoderFactory()
        decoders = {}
        for schema, channel, message in messages:
            topic = channel.topic
            counts[topic] += 1
            if schema.id not in decoders:
                decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
            try:
                m = decoders[schema.id](message.data)
            except Exception as e:  # a decoder error names the broken schema
                decode_errors += 1
                if decode_errors <= 3:
                    failures.append(f"{topic}: message {message.sequence} does not decode: {e!r}")
                continue
            seq = last_seq.get(topic, 0) + 1
            check(message.sequence == seq, f"{topic}: message numbered {message.sequence}, {seq} expected")
            last_seq[topic] = message.sequence
            check(message.log_time == message.publish_time, f"{topic}: log time is not the publish time")
            t = publish_ns(topic, m)
            if t is not None:
                check(message.log_time == t,
                      f"{topic}: log time {message.log_time}, the message's publish time {t}")
            rid = robot_id_of(topic)
            if rid is not None:
                check(m.robot_id == rid, f"{topic}: robot_id {m.robot_id}")
            if topic == "soccer/sim/ground_truth":
                check(m.team_size == summary["team_size"], f"ground truth: team size {m.team_size}")
            if topic == "soccer/referee/game_state":
                last_game = m
            if topic == "soccer/camera/frame":
                check(m.encoding == "rgb8" and m.width > 0 and len(m.data) == m.height * m.step,
                      f"frame {message.sequence}: {m.encoding} {m.width}x{m.height}, {len(m.data)} bytes")
        check(decode_errors == 0, f"{decode_errors} messages do not decode")
        for topic, n in rec["channels"].items():
            check(counts[topic] == n, f"{topic}: {counts[topic]} messages read, the summary {n}")
        check(sum(counts.values()) == rec["messages"], f"{sum(counts.values())} messages read, the summary {rec['messages']}")
        if a.control:
            ticks = sum(json.load(open(a.control))["ticks_by_mode"].values())
            check(counts["soccer/control/status"] == ticks,
                  f"{counts['soccer/control/status']} control statuses read, control published {ticks}")
        check(last_game is not None, "no game state")
        if last_game is not None:
            score = summary["score"]
            check((last_game.score_us, last_game.score_them) == (score["us"], score["them"]),
                  f"last score us {last_game.score_us} - {last_game.score_them}, the summary {score}")

        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        soccer = meta.get("soccer", {})
        check(soccer.get("prefix") == summary["prefix"], f"metadata prefix {soccer.get('prefix')}")
        check(soccer.get("team_size") == str(summary["team_size"]), f"metadata team size {soccer.get('team_size')}")
        names = [att.name for att in reader.iter_attachments()]
        check("stack.toml" in names, f"attachments {names}: no stack.toml")
        print(f"mcap check: {sum(counts.values())} messages on {len(by_id)} channels read, "
              f"{sum(counts.values()) - decode_errors} decoded; {dict(sorted(counts.items()))}")
    return report(failures)


def report(failures, shown=20):
    for f in failures[:shown]:
        print(f"FAIL: {f}", file=sys.stderr)
    if len(failures) > shown:
        print(f"FAIL: ... and {len(failures) - shown} more", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
