#!/usr/bin/env python3
"""A PyTorch-style world-model loop publishing its forecasts to occ4d-server.

Each tick: "perceive" the present (a toy street: a lead car and an oncoming car, both moving),
run the model on it (a torch.nn.Module over voxel tensors), turn the forecast tensors into the
sequence format's arrays without Python loops over voxels, and publish them with
occ4d.FramePublisher. The model here is a stand-in for a learned one (OccWorld, Drive-OccWorld):
it moves each occupied voxel along its backward flow, one step per dt. Swap in your network;
the publishing side stays the same. Without torch it falls back to the same maths in NumPy.

  occ4d-server --domain 5 &
  python3 python/examples/world_model_loop.py --domain 5 --frames 10
"""
import argparse
import sys
import time

import numpy as np

import occ4d

try:
    import torch
except ImportError:  # plain numpy works too
    torch = None

GRID = {"origin": [-25.6, -25.6, -2.0], "voxel_size": [0.4, 0.4, 0.5], "dims": [128, 128, 8]}
DT = 0.5
CAR, TRUCK, ROAD = 4, 10, 11


def perceive(t, ego_x):
    """Present voxels of the toy street in the ego frame: (cells (N,3) int, labels (N,), flow (N,3))."""
    size = np.array(GRID["voxel_size"])
    origin = np.array(GRID["origin"])
    objects = [  # label, world centre x at t, y, velocity x, half length, half width
        (CAR, 15.0 + 3.0 * t, 0.0, 3.0, 2.0, 0.9),
        (TRUCK, 40.0 - 6.0 * t, 3.5, -6.0, 4.0, 1.2),
    ]
    cells, labels, flows = [], [], []
    for label, cx, cy, vx, hl, hw in objects:
        x = np.arange(cx - hl, cx + hl, size[0]) - ego_x
        y = np.arange(cy - hw, cy + hw, size[1])
        z = np.array([-1.25, -0.75, -0.25])
        X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        c = np.floor((pts - origin) / size).astype(np.int64)
        ok = np.all((c >= 0) & (c < GRID["dims"]), axis=1)
        c, pts = c[ok], pts[ok]
        # Backward centripetal flow: from the voxel to its object's centre one dt ago.
        centre_before = np.array([cx - vx * DT - ego_x, cy, -0.75])
        cells.append(c)
        labels.append(np.full(len(c), label))
        flows.append(centre_before - pts)
    ground = np.stack(np.meshgrid(np.arange(128), np.arange(40, 88), [0], indexing="ij"), -1).reshape(-1, 3)
    cells.append(ground)
    labels.append(np.full(len(ground), ROAD))
    flows.append(np.zeros((len(ground), 3)))
    return np.concatenate(cells), np.concatenate(labels), np.concatenate(flows).astype(np.float32)


if torch is not None:
    class KinematicWorldModel(torch.nn.Module):
        """Voxels in, future voxels out: each movable voxel moves by its object's motion per step.

        The motion of a voxel's object is mean(voxel) - mean(voxel + flow) over the voxels whose
        flow points at the same centre; a learned model predicts this directly."""

        def __init__(self, voxel_size, steps):
            super().__init__()
            self.register_buffer("voxel_size", torch.tensor(voxel_size, dtype=torch.float32))
            self.steps = steps

        def forward(self, cells, labels, flow):
            pos = (cells.float() + 0.5) * self.voxel_size
            target = torch.round((pos + flow) / 0.5)  # object ids: where the flows point
            _, obj = torch.unique(target, dim=0, return_inverse=True)
            n = int(obj.max()) + 1
            count = torch.zeros(n).index_add_(0, obj, torch.ones(len(obj)))
            mean_pos = torch.zeros(n, 3).index_add_(0, obj, pos) / count[:, None]
            mean_tgt = torch.zeros(n, 3).index_add_(0, obj, pos + flow) / count[:, None]
            motion = (mean_pos - mean_tgt)[obj]
            motion[flow.abs().sum(dim=1) == 0] = 0
            out = []
            for j in range(self.steps):  # a loop over steps, not voxels
                moved = cells + torch.round(j * motion / self.voxel_size).long()
                out.append((moved, labels, flow))
            return out


def forecast_numpy(cells, labels, flow, steps):
    size = np.array(GRID["voxel_size"])
    pos = (cells + 0.5) * size
    _, obj = np.unique(np.round((pos + flow) / 0.5), axis=0, return_inverse=True)
    obj = obj.ravel()
    count = np.bincount(obj)
    mean_pos = np.stack([np.bincount(obj, pos[:, k]) for k in range(3)], 1) / count[:, None]
    mean_tgt = np.stack([np.bincount(obj, (pos + flow)[:, k]) for k in range(3)], 1) / count[:, None]
    motion = (mean_pos - mean_tgt)[obj]
    motion[np.abs(flow).sum(axis=1) == 0] = 0
    return [(cells + np.round(j * motion / size).astype(np.int64), labels, flow) for j in range(steps)]


def to_step(cells, labels, flow):
    """Forecast tensors -> the sequence format's arrays, keeping the voxels inside the grid."""
    cells, labels, flow = (np.asarray(a) for a in (cells, labels, flow))
    ok = np.all((cells >= 0) & (cells < GRID["dims"]), axis=1)
    cells, labels, flow = cells[ok], labels[ok], flow[ok]
    _, first = np.unique(np.ravel_multi_index(cells.T, GRID["dims"]), return_index=True)  # one row per cell
    cells, labels, flow = cells[first], labels[first], flow[first]
    sem = np.hstack([cells, labels[:, None]]).astype(np.int32)
    movable = np.abs(flow).sum(axis=1) > 0
    return {"semantics": sem, "probability": np.full(len(sem), 0.9, np.float32),
            "flow": np.hstack([cells[movable], flow[movable]]).astype(np.float32)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--frames", type=int, default=8, help="forecasts to publish")
    ap.add_argument("--steps", type=int, default=5, help="future steps per forecast (j = 0..steps-1)")
    ap.add_argument("--ego-speed", type=float, default=5.0, help="m/s along world x")
    ap.add_argument("--period", type=float, default=0.0, help="seconds to sleep between frames")
    args = ap.parse_args()

    pub = occ4d.FramePublisher(domain=args.domain, timeout=10.0, source_id="world-model-example")
    if not pub.wait_for_server(10.0):
        sys.exit("no occ4d-server on domain %d" % args.domain)
    model = KinematicWorldModel(GRID["voxel_size"], args.steps) if torch is not None else None
    for k in range(args.frames):
        t = k * DT
        ego_x = args.ego_speed * t
        cells, labels, flow = perceive(t, ego_x)
        if model is not None:
            with torch.no_grad():
                future = model(torch.from_numpy(cells), torch.from_numpy(labels), torch.from_numpy(flow))
            future = [tuple(x.numpy() for x in step) for step in future]
        else:
            future = forecast_numpy(cells, labels, flow, args.steps)
        T = np.eye(4)
        T[0, 3] = ego_x
        seq = pub.publish_forecast(stamp=t, T_world_ego=T, grid=GRID, steps=[to_step(*s) for s in future], dt=DT)
        print("published forecast %d at t = %.1f s (%s): %d voxels now" %
              (seq, t, "torch" if model is not None else "numpy", len(cells)), flush=True)
        if args.period > 0:
            time.sleep(args.period)


if __name__ == "__main__":
    main()
