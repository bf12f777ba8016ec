"""An independent zenoh subscriber (PyPI's eclipse-zenoh, not the Rust crate) for
tests/remote.rs: connects to ENDPOINT with scouting off, subscribes to the three keys of
the controller on PREFIX (docs/recording.md, "What crosses the network") until COUNT
telemetry samples came, and prints one JSON object: the telemetry, tracking and histogram
messages, each with its receive time (CLOCK_MONOTONIC, ns).

Every histogram message is checked here, from its buckets alone: each metric's `count`
is the sum of its bucket counts, and its percentiles are recomputed as HdrHistogram
defines them (the value of the first bucket whose running count reaches
max(1, ceil(q * count)); the maximum is the last bucket's value). A mismatch exits 1.

    python zenoh_sub.py tcp/10.0.0.1:7447 PREFIX 20
"""

import json
import math
import sys
import time

import zenoh

METRICS = ("wake_lateness", "compute_time", "state_age", "state_to_torque")


def percentile(buckets, count, q):
    """The bucket holding the quantile: (its value, the next bucket's value or inf)."""
    target = max(1, math.ceil(q * count))
    running = 0
    for i, (value, n) in enumerate(buckets):
        running += n
        if running >= target:
            return value, buckets[i + 1][0] if i + 1 < len(buckets) else math.inf
    raise AssertionError(f"buckets hold {running} < {target}")


def check_histograms(msg):
    """The figures of one histogram message, recomputed from its buckets."""
    counts = {}
    for name in METRICS:
        m = msg["metrics"][name]
        buckets = sorted((v, n) for v, n in m["buckets"])
        total = sum(n for _, n in buckets)
        if total != m["count"]:
            sys.exit(f"histograms #{msg['sequence']} {name}: count {m['count']}, buckets sum {total}")
        if total:
            want = {
                "p50_ns": percentile(buckets, total, 0.5),
                "p99_ns": percentile(buckets, total, 0.99),
                "p999_ns": percentile(buckets, total, 0.999),
                "max_ns": (buckets[-1][0], math.inf),
            }
            # HDR reports a bucket's highest equivalent value: inside [bucket, next bucket).
            for field, (lo, hi) in want.items():
                if not lo <= m[field] < hi:
                    sys.exit(f"histograms #{msg['sequence']} {name}.{field}: {m[field]}, recomputed bucket [{lo}, {hi})")
        counts[name] = total
    return counts


def main():
    endpoint, prefix, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    out = {"telemetry": [], "tracking": [], "histograms": []}
    deadline = time.monotonic() + 40
    with zenoh.open(conf) as session:
        print(f"zenoh_sub: session open to {endpoint}", file=sys.stderr, flush=True)
        subs = {k: session.declare_subscriber(f"rac/{prefix}/{k}") for k in out}
        while len(out["telemetry"]) < count and time.monotonic() < deadline:
            idle = True
            for kind, sub in subs.items():
                sample = sub.try_recv()
                if sample is None:
                    continue
                idle = False
                received_ns = time.monotonic_ns()
                value = json.loads(sample.payload.to_bytes())
                if kind == "histograms":
                    value = {
                        "sequence": value["sequence"],
                        "interval_end_ns": value["interval_end_ns"],
                        "counts": check_histograms(value),
                    }
                value["received_ns"] = received_ns
                value["key"] = str(sample.key_expr)
                out[kind].append(value)
            if idle:
                time.sleep(0.001)
        print(
            "zenoh_sub: " + ", ".join(f"{len(v)} {k}" for k, v in out.items()),
            file=sys.stderr,
            flush=True,
        )
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
