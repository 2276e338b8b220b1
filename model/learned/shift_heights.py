#!/usr/bin/python3
"""A copy of an occ4d-sim set in which every movable instance sits at its own random height.

The simulator's objects all stand on one ground plane: their lowest voxel is in layer 7 (layer 6
at most) and the learned network's height outputs (movable top / bottom layer per column) learned
that. Real objects do not keep to it: on the nuScenes sequence the movable columns' lowest voxels
spread over layers 4-10 (wheels at ground level, the raised bodies and arms of construction
vehicles) and their tops up to 16 (MODEL_CARD.md, "Real data: what was wrong"). This copy moves each
instance (the ground truth's instance id, the same at every frame) up or down by its own shift
of U{lo..hi} layers, in the ground truth (semantics, segmentation, instance, flow) and in the
observations (the observed movable voxels of a column that an instance holds in the ground truth
of that frame), so that a forecaster whose heights come from what it sees is scored fairly and
one whose heights are fixed is not. Static voxels in a cell a moved object takes are dropped.
Used as a model-selection proxy on seed 102 only (never on held-out or real data).

  /usr/bin/python3 model/learned/shift_heights.py SRC_SET DST_SET [--seed 0] [--shift -2 3]
"""

import argparse
import json
import os
import shutil
import zlib

import numpy as np

NX, NY, NZ = 200, 200, 16
MOVABLE = np.array([2, 3, 4, 5, 6, 7, 9, 10])


def cell(a):
    return (a[:, 0].astype(np.int64) * NY + a[:, 1]) * NZ + a[:, 2]


def col(a):
    return a[:, 0].astype(np.int64) * NY + a[:, 1]


def shifted(arr, dz):
    """arr (N, >=3) int/float with x, y, z first; dz (N,) layers -> (moved copy, keep mask)."""
    out = arr.copy()
    out[:, 2] = arr[:, 2] + dz
    keep = (out[:, 2] >= 0) & (out[:, 2] < NZ)
    return out, keep


def instance_shift_of_columns(inst, shift_of):
    """inst (K, 4) x, y, z, id of one frame -> dict column -> shift (layers)."""
    d = {}
    for c, i in zip(col(inst), inst[:, 3]):
        d.setdefault(int(c), shift_of[int(i)])
    return d


def move_semantics(sem, colshift, extra=None):
    """sem (N, 4) x, y, z, class: movable voxels in a shifted column move; static voxels in a cell
    a movable voxel now holds are dropped. extra: arrays aligned with sem (e.g. probability)."""
    mov = np.isin(sem[:, 3], MOVABLE)
    dz = np.array([colshift.get(int(c), 0) for c in col(sem)], np.int64) * mov
    moved, keep = shifted(sem, dz)
    taken = set(cell(moved[mov & keep]).tolist())
    st_ok = ~mov & ~np.isin(cell(moved), list(taken))
    sel = (mov & keep) | st_ok
    out = moved[sel]
    ex = [e[sel] for e in extra] if extra else []
    _, first = np.unique(cell(out), return_index=True)  # one entry per cell
    order = np.sort(first)
    out = out[order]
    ex = [e[order] for e in ex]
    srt = np.argsort(cell(out), kind="stable")
    return out[srt], [e[srt] for e in ex]


def move_listed(arr, colshift):
    """Entries all movable (segmentation, instance, flow): every one in a shifted column moves."""
    if len(arr) == 0:
        return arr
    dz = np.array([colshift.get(int(c), 0) for c in col(arr.astype(np.int64))], np.int64)
    moved, keep = shifted(arr, dz.astype(arr.dtype))
    out = moved[keep]
    k = cell(out.astype(np.int64))
    _, first = np.unique(k, return_index=True)
    out = out[np.sort(first)]
    return out[np.argsort(cell(out.astype(np.int64)), kind="stable")]


def process(src, dst, rng, lo, hi):
    m = json.load(open(os.path.join(src, "manifest.json")))
    os.makedirs(dst, exist_ok=True)
    frames = sorted(f for f in os.listdir(src) if f.startswith("frame_"))
    ids = set()
    for f in frames:
        ids.update(np.load(os.path.join(src, f))["instance"][:, 3].tolist())
    shift_of = {i: int(rng.integers(lo, hi + 1)) for i in sorted(ids)}
    colshift_at = {}
    for f in frames:
        z = np.load(os.path.join(src, f))
        cs = instance_shift_of_columns(z["instance"], shift_of)
        colshift_at[int(f[6:8])] = cs
        sem, _ = move_semantics(z["semantics"], cs)
        np.savez(os.path.join(dst, f), semantics=sem, segmentation=move_listed(z["segmentation"], cs),
                 instance=move_listed(z["instance"], cs), flow=move_listed(z["flow"], cs))
    for f in sorted(x for x in os.listdir(src) if x.startswith("observed_")):
        z = np.load(os.path.join(src, f))
        cs = colshift_at.get(int(f[9:11]), {})  # observed_k is the frame_k of the same time
        sem, (prob,) = move_semantics(z["semantics"], cs, [z["probability"]])
        out = {k: z[k] for k in z.files}
        out.update(semantics=sem, probability=prob, flow=move_listed(z["flow"], cs))
        np.savez(os.path.join(dst, f), **out)
    for f in os.listdir(src):
        if not f.endswith(".npz"):
            shutil.copy(os.path.join(src, f), os.path.join(dst, f))
    return m["name"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--shift", type=int, nargs=2, default=(-2, 3), metavar=("LO", "HI"))
    a = ap.parse_args()
    os.makedirs(a.dst, exist_ok=True)
    for f in os.listdir(a.src):
        if not os.path.isdir(os.path.join(a.src, f)):
            shutil.copy(os.path.join(a.src, f), os.path.join(a.dst, f))
    for d in sorted(os.listdir(a.src)):
        if os.path.isfile(os.path.join(a.src, d, "manifest.json")):
            rng = np.random.default_rng([a.seed, zlib.crc32(d.encode())])
            process(os.path.join(a.src, d), os.path.join(a.dst, d), rng, *a.shift)


if __name__ == "__main__":
    main()
