#!/usr/bin/python3
"""Where the network's forecast is lost on a set: its bird's-eye movable columns against the
present repeated, then the same columns as voxels with the network's own layers, with the
present observation's layers in the same column, and with the ground truth's (an upper bound).
Reads a set in the simulator's format (occ4d-sim -o, or occ4d-import for real data); prints
figures only (nothing of the data is written).

  /usr/bin/python3 model/learned/diagnose.py /tmp/real-coarse [--weights model/learned/learned.pt]

MODEL_CARD.md ("Real data: what was wrong") has its output on the real sequence and seed 102."""

import argparse
import glob
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from occ4d_learned_data import load_sequence  # noqa: E402
from occ4d_learned_net import FRAMES, MOVABLE, NX, NY, NZ, PER_FRAME, STEPS, WorldNet  # noqa: E402


def voxels(path, key="semantics"):
    s = np.load(path)[key]
    s = s[np.isin(s[:, 3], MOVABLE)]
    g = np.zeros((NX, NY, NZ), bool)
    g[s[:, 0], s[:, 1], s[:, 2]] = True
    return g


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("set")
    ap.add_argument("--weights", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "learned.pt"))
    ap.add_argument("--count", type=int, default=24)
    a = ap.parse_args()
    torch.set_num_threads(1)
    net = WorldNet()
    net.load_state_dict(torch.load(a.weights))
    net.eval()
    zz = np.arange(NZ)[None, None, :]
    col = {k: np.zeros((STEPS, 2)) for k in ("network", "present repeated")}
    vox = {k: np.zeros((STEPS, 2)) for k in ("present repeated", "network layers", "observed layers", "true layers")}
    bots = {"network": np.zeros(NZ + 1), "truth": np.zeros(NZ + 1)}
    for d in sorted(glob.glob(os.path.join(a.set, "seq_*")))[:a.count]:
        x, y = load_sequence(d)
        with torch.no_grad():
            o = net(torch.from_numpy(x)[None]).view(STEPS, 5, NX, NY).numpy()
        present = x[(FRAMES - 1) * PER_FRAME] > 0
        ob = voxels(os.path.join(d, "observed_02.npz"))
        for j in range(STEPS):
            g = y[j, 0] > 0.5
            p = o[j, 0] >= 0.0  # p >= 0.5, what the network was selected at
            for k, c in (("network", p), ("present repeated", present)):
                col[k][j] += [(c & g).sum(), (c | g).sum()]
            gv = voxels(os.path.join(d, f"frame_{3 + j:02d}.npz"))
            top = np.clip(np.rint(o[j, 3] * NZ), 1, NZ)
            bot = np.clip(np.rint(o[j, 4] * NZ), 0, top - 1)
            netv = p[:, :, None] & (zz >= bot[:, :, None]) & (zz < top[:, :, None])
            obsv = netv.copy()
            m = p & ob.any(2)
            obsv[m] = ob[m]
            truev = netv.copy()
            m = p & gv.any(2)
            truev[m] = gv[m]
            for k, v in (("present repeated", ob), ("network layers", netv), ("observed layers", obsv),
                         ("true layers", truev)):
                vox[k][j] += [(v & gv).sum(), (v | gv).sum()]
            both = p & g
            bots["network"] += np.bincount(bot[both].astype(int), minlength=NZ + 1)
            bots["truth"] += np.bincount(np.rint(y[j, 2] * NZ)[both].astype(int), minlength=NZ + 1)
    print(f"{a.set}: movable-column IoU per future step (%), p >= 0.5")
    for k, v in col.items():
        print(f"  {k:18s}", " ".join(f"{100 * i / max(u, 1):5.1f}" for i, u in v),
              f"| pooled {100 * v[:, 0].sum() / max(v[:, 1].sum(), 1):5.1f}")
    print("movable-voxel IoU per future step (%), the network's columns with the layers of:")
    for k, v in vox.items():
        print(f"  {k:18s}", " ".join(f"{100 * i / max(u, 1):5.1f}" for i, u in v),
              f"| pooled {100 * v[:, 0].sum() / max(v[:, 1].sum(), 1):5.1f}")
    print("lowest movable layer of the columns both the network and the truth hold (share %, layers 0-16):")
    for k, v in bots.items():
        print(f"  {k:8s}", " ".join(f"{100 * c / max(v.sum(), 1):3.0f}" for c in v))


if __name__ == "__main__":
    main()
