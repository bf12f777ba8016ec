"""A hostile publisher for tests/remote.rs (PyPI's eclipse-zenoh): listens on ENDPOINT as
a gateway would, waits for a subscriber, then publishes on the keys of PREFIX a valid
sample (tracking, telemetry, histograms), the malformed, oversized and non-finite
messages below, a second valid sample, and goes away. Prints how many hostile messages it
sent on each key, as JSON.

    python zenoh_hostile.py tcp/10.0.0.2:7448 PREFIX
"""

import copy
import json
import sys
import time

import zenoh

STATS = {"count": 20, "p50_ns": 20095, "p99_ns": 41215, "p999_ns": 41215, "max_ns": 41215}


def telemetry(seq, ticks):
    return {
        "sequence": seq, "timestamp_ns": time.monotonic_ns(), "gateway_ns": time.monotonic_ns(),
        "controller_instance": 77, "controller_start_ns": 1, "plant_instance": 78,
        "ticks": ticks, "overruns": 0, "late_states": 0, "reused_states": 0,
        "skipped_states": 0, "host_stalls": 0, "fault_count": 0, "last_state_sequence": ticks,
        "last_command_sequence": ticks, "control_rate_hz": 200.0, "contact_ticks": ticks // 10,
        "contact_force_n": 4.5, "max_contact_force_n": 9.0, "fault_code": 0,
        "faulted": False, "timing_mode": 1, "law": 1,
        "wake_lateness": dict(STATS), "compute_time": dict(STATS), "state_age": dict(STATS),
        "state_to_torque": dict(STATS),
    }


def tracking(seq, error):
    return {
        "sequence": seq, "controller_instance": 77, "timestamp_ns": time.monotonic_ns(),
        "gateway_ns": time.monotonic_ns(), "position_error_m": error,
        "orientation_error_rad": 0.01, "tip_position_desired_m": [0.5, 0.0, 0.4],
        "tip_position_actual_m": [0.5, 0.0, 0.4 - error],
        "tip_orientation_desired": [0.0, 1.0, 0.0, 0.0],
        "tip_orientation_actual": [0.0, 0.6, 0.8, 0.0],
    }


def histograms(seq):
    metric = {"truncated": 0, "count": 20, "p50_ns": 20095, "p99_ns": 41215,
              "p999_ns": 41215, "max_ns": 41215, "buckets": [[20095, 18], [41215, 2]]}
    end = time.monotonic_ns()
    return {
        "sequence": seq, "controller_instance": 77, "interval_start_ns": end - 100_000_000,
        "interval_end_ns": end, "gateway_ns": end, "lowest_discernible_ns": 1,
        "highest_trackable_ns": 10_000_000_000, "significant_figures": 2,
        "metrics": {m: copy.deepcopy(metric) for m in
                    ("wake_lateness", "compute_time", "state_age", "state_to_torque")},
    }


def with_(doc, path, value):
    doc = copy.deepcopy(doc)
    *parents, last = path
    target = doc
    for p in parents:
        target = target[p]
    target[last] = value
    return doc


def hostile():
    """(key, raw bytes) of every hostile message."""
    t, tr, h = telemetry(9, 300), tracking(9, 0.02), histograms(9)
    raw = lambda d: json.dumps(d).encode()  # noqa: E731
    del_field = copy.deepcopy(t)
    del del_field["ticks"]
    return [
        ("telemetry", b"{not json"),
        ("telemetry", json.dumps(with_(t, ["control_rate_hz"], float("nan"))).encode()),  # NaN literal
        ("telemetry", raw(with_(t, ["ticks"], -1))),
        ("telemetry", raw(with_(t, ["compute_time", "p99_ns"], "fast"))),
        ("telemetry", raw(with_(t, ["max_contact_force_n"], -3.0))),
        ("telemetry", raw(del_field)),
        ("telemetry", b"[1, 2, 3]"),
        ("telemetry", b" " * (1 << 20)),  # 1 MiB
        ("tracking", json.dumps(with_(tr, ["position_error_m"], float("inf"))).encode()),
        ("tracking", raw(tr).replace(b'"orientation_error_rad": 0.01', b'"orientation_error_rad": 1e400')),
        ("tracking", raw(with_(tr, ["tip_position_actual_m"], [1.0, 2.0]))),
        ("tracking", raw(with_(tr, ["tip_orientation_desired"], [2.0, 0.0, 0.0, 0.0]))),
        ("histograms", raw(with_(h, ["metrics", "compute_time", "count"], 21))),
        ("histograms", raw(with_(h, ["metrics", "state_age", "buckets"], [[5, 0]]))),
        ("histograms", raw(with_(h, ["metrics", "state_age", "buckets"], [[5, 1]] * 600))),
        ("histograms", raw(with_(h, ["metrics", "wake_lateness", "buckets"], [[5, 2**63]]))),
        ("histograms", raw(with_(h, ["significant_figures"], 9))),
        ("histograms", b"x" * (3 << 20)),  # 3 MiB
        ("evil", b"{}"),
    ]


def main():
    endpoint, prefix = sys.argv[1], sys.argv[2]
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    sent = {}
    with zenoh.open(conf) as session:
        pubs = {}

        def put(kind, payload):
            if kind not in pubs:
                pubs[kind] = session.declare_publisher(
                    f"rac/{prefix}/{kind}", congestion_control=zenoh.CongestionControl.BLOCK)
            pubs[kind].put(payload)

        probe = session.declare_publisher(f"rac/{prefix}/telemetry")
        deadline = time.monotonic() + 20
        while not probe.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        put("tracking", json.dumps(tracking(1, 0.05)))
        put("telemetry", json.dumps(telemetry(1, 100)))
        put("histograms", json.dumps(histograms(1)))
        for kind, payload in hostile():
            put(kind, payload)
            sent[kind] = sent.get(kind, 0) + 1
        put("tracking", json.dumps(tracking(2, 0.04)))
        put("telemetry", json.dumps(telemetry(2, 200)))
        put("histograms", json.dumps(histograms(2)))
        time.sleep(1.0)
    print(json.dumps(sent))


if __name__ == "__main__":
    main()
