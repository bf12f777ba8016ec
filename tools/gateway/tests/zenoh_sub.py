"""An independent zenoh subscriber (PyPI's eclipse-zenoh, not the Rust crate) for
tests/remote.rs: connects to ENDPOINT with scouting off, takes COUNT samples on KEY and
prints them as one JSON array, each with its receive time (CLOCK_MONOTONIC, ns).

    python zenoh_sub.py tcp/10.0.0.1:7447 rac/PREFIX/telemetry 10
"""

import json
import sys
import time

import zenoh


def main():
    endpoint, key, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    out = []
    deadline = time.monotonic() + 30
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(key)
        while len(out) < count and time.monotonic() < deadline:
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.001)
                continue
            value = json.loads(sample.payload.to_bytes())
            value["received_ns"] = time.monotonic_ns()
            value["key"] = str(sample.key_expr)
            out.append(value)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
