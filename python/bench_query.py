#!/usr/bin/env python3
"""Python call overhead on a single-point occupancy query, against the C++ client's round trip,
measured in one run: one occ4d-server, one client, batches of Python calls (occ4d.Client.occupancy)
and of C++ calls (the same client's C++ occupancy, timed in C++) interleaved, p50 and p99 of each.

  PYTHONPATH=build/python /usr/bin/python3 python/bench_query.py --server build/server/daemon/occ4d-server
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

import occ4d


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--server", required=True, help="occ4d-server binary")
    ap.add_argument("--domain", type=int, default=196)
    ap.add_argument("--batches", type=int, default=20)
    ap.add_argument("--batch", type=int, default=200, help="calls per batch")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    server = subprocess.Popen([args.server, "--domain", str(args.domain), "--log-level", "warn", "--set", "forecaster=none"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        pub = occ4d.FramePublisher(domain=args.domain, timeout=20.0, source_id="bench")
        if not pub.wait_for_server(20.0):
            sys.exit("no server")
        grid = {"origin": [-10.0, -10.0, -2.0], "voxel_size": [0.5, 0.5, 0.5], "dims": [40, 40, 8]}
        sem = np.array([[24, 20, 4, 4], [25, 20, 4, 4]], np.int32)
        pub.publish_forecast(stamp=1.0, T_world_ego=np.eye(4), grid=grid, steps=[{"semantics": sem}])
        c = occ4d.Client(domain=args.domain, timeout=10.0)
        while c.status()["frames_fused"] < 1:
            time.sleep(0.05)
        point = np.array([[2.25, 0.25, 0.25]])
        assert c.occupancy(point)["state"][0] == occ4d.OCCUPIED
        for _ in range(200):  # warm up both paths
            c.occupancy(point)
        c._time_cpp_occupancy(point[0], 200)
        py_t, cpp_t = [], []
        clock = time.perf_counter
        for _ in range(args.batches):
            for _ in range(args.batch):
                t0 = clock()
                c.occupancy(point)
                py_t.append(clock() - t0)
            cpp_t.extend(c._time_cpp_occupancy(point[0], args.batch))
        py_t, cpp_t = np.array(py_t) * 1e6, np.array(cpp_t) * 1e6
        r = {"calls_each": len(py_t), "python_p50_us": float(np.median(py_t)), "cpp_p50_us": float(np.median(cpp_t)),
             "python_p99_us": float(np.percentile(py_t, 99)), "cpp_p99_us": float(np.percentile(cpp_t, 99))}
        r["ratio_p50"] = r["python_p50_us"] / r["cpp_p50_us"]
        r["overhead_p50_us"] = r["python_p50_us"] - r["cpp_p50_us"]
        if args.json:
            print(json.dumps(r))
        else:
            print("single-point occupancy round trip, %d calls each, interleaved batches of %d" % (len(py_t), args.batch))
            print("  C++ client:    p50 %7.1f us  p99 %7.1f us" % (r["cpp_p50_us"], r["cpp_p99_us"]))
            print("  Python client: p50 %7.1f us  p99 %7.1f us" % (r["python_p50_us"], r["python_p99_us"]))
            print("  Python / C++ p50: %.3fx (+%.1f us per call); target <= 1.2x" % (r["ratio_p50"], r["overhead_p50_us"]))
    finally:
        server.terminate()
        server.wait(timeout=30)


if __name__ == "__main__":
    main()
