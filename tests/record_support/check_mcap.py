"""Independent check of a flutterlab recording with the Python `mcap` reader.

Usage: python3 check_mcap.py FILE. Prints one JSON document: messages per topic, samples (the
/samples messages hold blocks: columns per channel), schema and message encodings, the first
sample block, the marker notes, and whether every message's JSON parsed, every block's columns
are as long as its times, and every log_time matches time_zero + t_s (of a block's first
sample).
"""
import json
import sys

from mcap.reader import make_reader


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
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            body = json.loads(message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            encodings[channel.topic] = [schema.encoding, channel.message_encoding]
            json.loads(schema.data)  # every schema is a JSON document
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
