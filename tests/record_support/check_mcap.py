"""Independent check of a flutterlab recording with the Python `mcap` reader.

Usage: python3 check_mcap.py FILE. Prints one JSON document: messages per topic, samples (the
/samples messages hold one ROS 2 CDR sample each, decoded by `mcap_ros2`, or JSON blocks of
columns per channel from earlier builds), schema and message encodings, the first sample (as a
block of one for CDR), the marker notes, and whether every message parsed, every block's columns
are as long as its times, and every log_time matches time_zero + t_s (of a block's first
sample).
"""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

CDR_FIELDS = {
    "plunge": "plunge_m", "pitch": "pitch_rad", "balance_fy": "balance_fy_n",
    "balance_tz": "balance_tz_nm", "accel_h": "accel_h_m_s2", "accel_a": "accel_a_rad_s2",
    "pitot": "pitot_pa", "sniffer": "sniffer_v", "flap": "flap_rad",
}


def main(path):
    counts = {}
    samples = 0
    columns_ok = True
    encodings = {}
    first_sample = None
    markers = []
    zero = None
    time_base_ok = True
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        stats = summary.statistics
        calibration = None
        ros2 = DecoderFactory()
        decoders = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding == "cdr":
                if schema.id not in decoders:
                    decoders[schema.id] = ros2.decoder_for("cdr", schema)
                decoded = decoders[schema.id](message.data)
                # One sample: its time in ns, a float32 per channel; counts from the
                # calibration of /profile (or the channel's metadata).
                if calibration is None:
                    calibration = (json.loads(channel.metadata["calibration.scale"]),
                                   json.loads(channel.metadata["calibration.offset"]))
                scale, offset = calibration
                values = {name: [getattr(decoded, field)] for name, field in CDR_FIELDS.items()}
                raw = {name: [round((v[0] - offset[i]) / scale[i])]
                       for i, (name, v) in enumerate(values.items())}
                body = {"t_s": [decoded.t_ns / 1e9], "values": values, "counts": raw}
            else:
                body = json.loads(message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            encodings[channel.topic] = [schema.encoding, channel.message_encoding]
            if schema.encoding == "ros2msg":
                assert b"float32 plunge_m" in schema.data
            else:
                json.loads(schema.data)  # every JSON schema is a JSON document
            if channel.topic == "/profile":
                zero = body["time_zero_unix_ns"]
            t = body["t_s"]
            if channel.topic == "/samples":
                n = len(t)
                samples += n
                for part in ("counts", "values"):
                    for column in body.get(part, {}).values():
                        columns_ok = columns_ok and len(column) == n
                t = t[0]
                if first_sample is None:
                    first_sample = body
            if zero is not None and message.log_time != zero + round(t * 1e9):
                time_base_ok = False
            if channel.topic == "/events" and body["kind"] == "marker":
                markers.append(body["note"])
    print(json.dumps({
        "counts": counts,
        "samples": samples,
        "columns_ok": columns_ok,
        "encodings": encodings,
        "first_sample": first_sample,
        "markers": markers,
        "time_base_ok": time_base_ok,
        "stats_message_count": stats.message_count,
        "chunk_count": stats.chunk_count,
    }))


if __name__ == "__main__":
    main(sys.argv[1])
