"""An independent reader of what socrates's ROS 2 bridge and recorder write.

It shares no code with socrates: rosbags (a pure-Python CDR and ROS 2 type system), the
eclipse-zenoh Python bindings, and the mcap / mcap-ros2-support packages. tests/ros2_bridge.rs
and services/socrates/tests/record.rs run it and compare what it prints (JSON, last line) with
what socrates meant to send.

    check.py types TYPE...                  hashes (Humble, Jazzy, Kilted) and definitions
    check.py listen ENDPOINT DOMAIN SECONDS  subscribe to the bridge, publish /cmd_vel, report
    check.py mcap FILE                       open a recording, decode one message per channel
"""

import json
import sys
import threading
import time

from rosbags.typesys import Stores, get_typestore


def types(names):
    out = {}
    for name in names:
        row = {}
        for store in (Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY, Stores.ROS2_KILTED):
            ts = get_typestore(store)
            row[store.name.lower()] = ts.hash_rihs01(name)
        jazzy = get_typestore(Stores.ROS2_JAZZY)
        row["definition"] = jazzy.generate_msgdef(name, ros_version=2)[0]
        out[name] = row
    print(json.dumps(out))


def jpeg_size(data):
    """Width and height from a JPEG's start-of-frame segment."""
    i = 2
    while i + 9 < len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        length = int.from_bytes(data[i + 2:i + 4], "big")
        if marker in (0xC0, 0xC1, 0xC2):
            h = int.from_bytes(data[i + 5:i + 7], "big")
            w = int.from_bytes(data[i + 7:i + 9], "big")
            return [w, h]
        i += 2 + length
    return None


def grid_digest(values):
    """Counts per cell value and a position-weighted checksum (the Rust side computes the same)."""
    checksum = 0
    for i, v in enumerate(values):
        checksum = (checksum + (i + 1) * (int(v) + 2)) % 1_000_000_007
    return {
        "free": sum(1 for v in values if v == 0),
        "occupied": sum(1 for v in values if v == 100),
        "unknown": sum(1 for v in values if v == -1),
        "checksum": checksum,
    }


def attachment_ok(att):
    return att is not None and len(att) == 33 and att[16] == 16


def listen(endpoint, domain, seconds):
    import zenoh
    import zenoh.ext

    ts = get_typestore(Stores.ROS2_JAZZY)
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "client",
        "connect": {"endpoints": [endpoint]},
        "scouting": {"multicast": {"enabled": False}},
    }))
    session = zenoh.open(conf)
    lock = threading.Lock()
    report = {"map": None, "tf": {}, "scan": None, "image": None, "counts": {}, "bad_attachments": 0,
              "sequences_increase": True, "keys": {}}
    last_seq = {}

    def note(sample):
        key = str(sample.key_expr)
        att = sample.attachment.to_bytes() if sample.attachment is not None else None
        topic = key.split("/")[1]
        with lock:
            report["counts"][topic] = report["counts"].get(topic, 0) + 1
            report["keys"][topic] = key
            if not attachment_ok(att):
                report["bad_attachments"] += 1
                return None
            seq = int.from_bytes(att[:8], "little", signed=True)
            if key in last_seq and seq <= last_seq[key]:
                report["sequences_increase"] = False
            last_seq[key] = seq
        return sample.payload.to_bytes()

    def on_map(sample):
        raw = note(sample)
        if raw is None:
            return
        m = ts.deserialize_cdr(raw, "nav_msgs/msg/OccupancyGrid")
        with lock:
            report["map"] = {
                "frame_id": m.header.frame_id,
                "width": int(m.info.width),
                "height": int(m.info.height),
                "resolution": float(m.info.resolution),
                "origin": [float(m.info.origin.position.x), float(m.info.origin.position.y)],
                **grid_digest(list(m.data)),
            }

    def on_tf(sample):
        raw = note(sample)
        if raw is None:
            return
        m = ts.deserialize_cdr(raw, "tf2_msgs/msg/TFMessage")
        import math
        with lock:
            for t in m.transforms:
                q = t.transform.rotation
                report["tf"][f"{t.header.frame_id}->{t.child_frame_id}"] = {
                    "x": float(t.transform.translation.x),
                    "y": float(t.transform.translation.y),
                    "yaw": 2.0 * math.atan2(float(q.z), float(q.w)),
                    "stamp_ns": int(t.header.stamp.sec) * 1_000_000_000 + int(t.header.stamp.nanosec),
                }

    def on_scan(sample):
        raw = note(sample)
        if raw is None:
            return
        m = ts.deserialize_cdr(raw, "sensor_msgs/msg/LaserScan")
        with lock:
            report["scan"] = {"frame_id": m.header.frame_id, "ranges": len(m.ranges),
                              "angle_min": float(m.angle_min), "angle_max": float(m.angle_max),
                              "angle_increment": float(m.angle_increment), "range_max": float(m.range_max)}

    def on_image(sample):
        raw = note(sample)
        if raw is None:
            return
        m = ts.deserialize_cdr(raw, "sensor_msgs/msg/CompressedImage")
        with lock:
            report["image"] = {"frame_id": m.header.frame_id, "format": m.format, "size": jpeg_size(bytes(m.data))}

    # The map is TRANSIENT_LOCAL and was published before this process started: only an
    # advanced subscriber that asks late publishers for their history gets it, as RViz does.
    subs = [
        zenoh.ext.declare_advanced_subscriber(
            session, f"{domain}/map/nav_msgs::msg::dds_::OccupancyGrid_/*", on_map,
            history=zenoh.ext.HistoryConfig(detect_late_publishers=True)),
        session.declare_subscriber(f"{domain}/tf/tf2_msgs::msg::dds_::TFMessage_/*", on_tf),
        session.declare_subscriber(f"{domain}/scan/sensor_msgs::msg::dds_::LaserScan_/*", on_scan),
        session.declare_subscriber(
            f"{domain}/camera/image/compressed/sensor_msgs::msg::dds_::CompressedImage_/*", on_image),
    ]
    time.sleep(1.0)
    report["liveliness"] = sorted(str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{domain}/**")
                                  if r.ok is not None)

    twist_type = "geometry_msgs/msg/Twist"
    hash_ = ts.hash_rihs01(twist_type)
    key = f"{domain}/cmd_vel/geometry_msgs::msg::dds_::Twist_/{hash_}"
    Twist = ts.types[twist_type]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]
    forward = ts.serialize_cdr(Twist(linear=Vector3(x=0.4, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0)),
                               twist_type)
    publisher = session.declare_publisher(key)
    gid = bytes(range(16))
    marks = {}
    # Phase 1: twists without the rmw_zenoh attachment (rmw_zenoh would drop them; so must the bridge).
    marks["bare_start"] = time.time_ns()
    for _ in range(10):
        publisher.put(bytes(forward))
        time.sleep(0.1)
    marks["bare_end"] = time.time_ns()
    time.sleep(0.5)
    # Phase 2: proper rmw_zenoh samples at 10 Hz.
    marks["drive_start"] = time.time_ns()
    for seq in range(1, 16):
        att = seq.to_bytes(8, "little", signed=True) + time.time_ns().to_bytes(8, "little", signed=True) + bytes([16]) + gid
        publisher.put(bytes(forward), attachment=att)
        time.sleep(0.1)
    marks["drive_end"] = time.time_ns()
    remaining = seconds - 4.5
    if remaining > 0:
        time.sleep(remaining)
    with lock:
        report["marks"] = marks
        out = json.dumps(report)
    for s in subs:
        s.undeclare()
    publisher.undeclare()
    session.close()
    print(out)


def mcap_check(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f)
        factory = DecoderFactory()
        summary = reader.get_summary()
        channels = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            channels[ch.topic] = {
                "encoding": ch.message_encoding,
                "schema": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "count": summary.statistics.channel_message_counts.get(cid, 0),
            }
        decoded = {}
        last = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic in ("/socrates/search_prior", "/tf"):
                last[channel.topic] = factory.decoder_for("cdr", schema)(message.data)
            if channel.topic in decoded:
                continue
            if channel.message_encoding == "cdr":
                ros_msg = factory.decoder_for("cdr", schema)(message.data)
                if channel.topic == "/tf":
                    decoded[channel.topic] = [t.child_frame_id for t in ros_msg.transforms]
                elif channel.topic == "/map":
                    decoded[channel.topic] = [ros_msg.info.width, ros_msg.info.height]
                elif channel.topic == "/camera/image/compressed":
                    decoded[channel.topic] = [ros_msg.format, jpeg_size(bytes(ros_msg.data))]
                else:
                    decoded[channel.topic] = type(ros_msg).__name__
            else:
                decoded[channel.topic] = sorted(json.loads(message.data).keys())
    prior = last.get("/socrates/search_prior")
    candidates = [m for m in prior.markers if m.ns == "candidates"] if prior else []
    tf = last.get("/tf")
    print(json.dumps({
        "channels": channels,
        "decoded": decoded,
        "last_prior_namespaces": sorted({m.ns for m in prior.markers}) if prior else [],
        "confirmed_candidates": sum(1 for m in candidates if m.color.g > 0.8 and m.color.r < 0.2),
        "last_tf_children": [t.child_frame_id for t in tf.transforms] if tf else [],
    }))


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "types":
        types(sys.argv[2:])
    elif cmd == "listen":
        listen(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]))
    elif cmd == "mcap":
        mcap_check(sys.argv[2])
    else:
        sys.exit(f"unknown command {cmd}")
