#!/usr/bin/env python3
"""A Python planner querying occ4d-server's fused forecasts.

It samples its own candidate trajectories as one NumPy array, scores them on the server
(Client.check: collisions and clearance against every future layer), keeps the safest, and
compares it with the server's own planner (Client.plan). It also asks where the lead car will
be (Client.flow with follow) and what is in the lane ahead (Client.box).

  python3 python/examples/world_model_loop.py --domain 5 --frames 6
  python3 python/examples/planner.py --domain 5
"""
import argparse

import numpy as np

import occ4d


def candidates(speed, steps=4, dt=0.5):
    """(T, steps, 3) [t, x, y]: constant accelerations x lateral offsets, in the ego frame."""
    t = dt * np.arange(1, steps + 1)
    acc = np.array([-3.0, -1.5, 0.0, 1.0])
    lat = np.array([-3.5, 0.0, 3.5])
    A, L = np.meshgrid(acc, lat, indexing="ij")
    x = np.maximum(speed * t[None, :] + 0.5 * A.reshape(-1, 1) * t[None, :] ** 2, 0)
    y = L.reshape(-1, 1) * np.minimum(t[None, :] / t[-1], 1.0)
    return np.stack([np.broadcast_to(t, x.shape), x, y], axis=-1), A.ravel(), L.ravel()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--speed", type=float, default=5.0, help="ego speed (m/s)")
    args = ap.parse_args()

    c = occ4d.Client(domain=args.domain, timeout=10.0)
    s = c.status()
    print("server: %d frames fused, newest t = %.2f s, %d layers" % (s["frames_fused"], s["newest_stamp"], len(s["layers"])))

    # Boxes are world-frame and axis-aligned: the lane ahead of the ego (it drives along world x here).
    ex, ey = s["T_world_ego"][0, 3], s["T_world_ego"][1, 3]
    ahead = c.box([ex, ey - 2, -2], [ex + 30, ey + 2, 1], t=0.0)
    print("in the lane ahead now: %d occupied voxels" % len(ahead["centers"]))
    movable = ahead["cls"] == 4
    if movable.any():
        nearest = ahead["centers"][movable][np.argmin(ahead["centers"][movable][:, 0])]
        f = c.flow(nearest[None, :], t=0.0, follow=1.5)
        if f["future_valid"][0]:
            print("lead car at world x = %.1f m will be at x = %.1f m in 1.5 s"
                  % (nearest[0], f["future_position"][0][0]))

    trajs, acc, lat = candidates(args.speed)
    scored = c.check(trajs, speed=args.speed)
    totals = np.array([r["cost"]["total"] for r in scored])
    collides = np.array([r["first_collision_t"] is not None for r in scored])
    best = int(np.argmin(np.where(collides, np.inf, totals))) if not collides.all() else int(np.argmin(totals))
    print("python planner: %d candidates, %d collide; best a = %+.1f m/s^2, lateral %+.1f m, cost %.2f"
          % (len(trajs), collides.sum(), acc[best], lat[best], totals[best]))

    p = c.plan(command="forward", horizon=4, speed=args.speed)
    wp = p["best"]["waypoints"]
    print("server planner: best of %d, cost %.2f, ends at (%.1f, %.1f), collision %s"
          % (p["candidates_evaluated"], p["best"]["cost"]["total"], wp[-1, 1], wp[-1, 2], bool(wp[:, 5].any())))
    return 0 if not collides[best] else 1


if __name__ == "__main__":
    raise SystemExit(main())
