"""occ4d-sim sequence directories -> the network's input and target tensors (layout in
occ4d_learned_net.py). The sequence format stores every frame in the present ego frame
(docs/SIMULATOR.md), so the history is already aligned; the C++ forecaster aligns the frames it
receives through their poses to reach the same layout."""

import json
import os
import sys
import time

import numpy as np

from occ4d_learned_net import (ACTION_SCALE, BANDS, FLOW_SCALE, FRAMES, IN_CH, MOVABLE, NX, NY, NZ,
                               PER_FRAME, STEPS)

_MOVABLE_LUT = np.zeros(32, bool)
_MOVABLE_LUT[list(MOVABLE)] = True


def encode_observed(sem, prob, flow):
    """One observed frame: sem (N,4) [x,y,z,label], prob (N,), flow (K,6) -> (PER_FRAME, NX, NY)."""
    out = np.zeros((PER_FRAME, NX, NY), np.float32)
    if len(sem) == 0:
        return out
    x, y, z, c = sem[:, 0], sem[:, 1], sem[:, 2], sem[:, 3]
    mov = _MOVABLE_LUT[c]
    mx, my, mz, mp = x[mov], y[mov], z[mov], prob[mov]
    np.maximum.at(out[0], (mx, my), mp)
    top = np.zeros((NX, NY), np.int32)
    np.maximum.at(top, (mx, my), mz + 1)
    bot = np.full((NX, NY), NZ, np.int32)
    np.minimum.at(bot, (mx, my), mz)
    has = top > 0
    out[1][has] = top[has] / NZ
    out[2][has] = bot[has] / NZ
    if len(flow):
        fx, fy = flow[:, 0].astype(np.int64), flow[:, 1].astype(np.int64)
        cnt = np.zeros((NX, NY), np.float32)
        np.add.at(cnt, (fx, fy), 1.0)
        sx = np.zeros((NX, NY), np.float32)
        sy = np.zeros((NX, NY), np.float32)
        np.add.at(sx, (fx, fy), flow[:, 3])
        np.add.at(sy, (fx, fy), flow[:, 4])
        nz = cnt > 0
        out[3][nz] = sx[nz] / cnt[nz] / FLOW_SCALE
        out[4][nz] = sy[nz] / cnt[nz] / FLOW_SCALE
    st = ~mov
    for b, (lo, hi) in enumerate(BANDS):
        k = st & (z >= lo) & (z < hi)
        np.maximum.at(out[5 + b], (x[k], y[k]), prob[k])
    return out


def encode_action(ego_xy):
    """Ego positions at j = 1..f in the present ego frame, (STEPS, 2) -> (2*STEPS,)."""
    a = np.zeros(2 * STEPS, np.float32)
    e = np.asarray(ego_xy, np.float32).reshape(-1, 2)[:STEPS]
    a[:2 * len(e)] = e.reshape(-1) / ACTION_SCALE
    return a


def encode_target(sem, flow):
    """One ground-truth future frame -> mov (NX,NY) 0/1, top, bot (layer / NZ), flow x, y (/FLOW_SCALE),
    flow valid mask. mov/top/bot from the fine-grained movable voxels, flow from the inflated ones."""
    t = np.zeros((6, NX, NY), np.float32)
    x, y, z, c = sem[:, 0], sem[:, 1], sem[:, 2], sem[:, 3]
    mov = _MOVABLE_LUT[c]
    mx, my, mz = x[mov], y[mov], z[mov]
    t[0][mx, my] = 1.0
    top = np.zeros((NX, NY), np.int32)
    np.maximum.at(top, (mx, my), mz + 1)
    bot = np.full((NX, NY), NZ, np.int32)
    np.minimum.at(bot, (mx, my), mz)
    has = top > 0
    t[1][has] = top[has] / NZ
    t[2][has] = bot[has] / NZ
    if len(flow):
        fx, fy = flow[:, 0].astype(np.int64), flow[:, 1].astype(np.int64)
        cnt = np.zeros((NX, NY), np.float32)
        np.add.at(cnt, (fx, fy), 1.0)
        sx = np.zeros((NX, NY), np.float32)
        sy = np.zeros((NX, NY), np.float32)
        np.add.at(sx, (fx, fy), flow[:, 3])
        np.add.at(sy, (fx, fy), flow[:, 4])
        nz = cnt > 0
        t[3][nz] = sx[nz] / cnt[nz] / FLOW_SCALE
        t[4][nz] = sy[nz] / cnt[nz] / FLOW_SCALE
        t[5][nz] = 1.0
    return t


def load_sequence(seq_dir):
    """(input (IN_CH, NX, NY), target (STEPS, 6, NX, NY)) of one sequence directory."""
    m = json.load(open(os.path.join(seq_dir, "manifest.json")))
    h, f = int(m["history"]), int(m["future"])
    dims = list(m["grid"]["dims"])
    if dims != [NX, NY, NZ] or h + 1 != FRAMES or f < STEPS:
        raise ValueError(f"{seq_dir}: the network needs the coarse grid {NX}x{NY}x{NZ}, h = {FRAMES - 1}, "
                         f"f >= {STEPS}; got dims {dims}, h = {h}, f = {f}")
    x = np.zeros((IN_CH, NX, NY), np.float32)
    for k in range(FRAMES):
        z = np.load(os.path.join(seq_dir, f"observed_{k:02d}.npz"))
        x[k * PER_FRAME:(k + 1) * PER_FRAME] = encode_observed(z["semantics"], z["probability"], z["flow"])
    x[FRAMES * PER_FRAME:] = encode_action(m["ego_trajectory"])[:, None, None]
    y = np.zeros((STEPS, 6, NX, NY), np.float32)
    for j in range(STEPS):
        z = np.load(os.path.join(seq_dir, f"frame_{h + 1 + j:02d}.npz"))
        y[j] = encode_target(z["semantics"], z["flow"])
    return x, y


def progress(done, total, t0, extra=""):
    w = 30
    n = int(w * done / max(total, 1))
    el = time.time() - t0
    eta = el / max(done, 1) * (total - done)
    sys.stderr.write(f"\r[{'#' * n}{'.' * (w - n)}] {done}/{total} {el:5.0f}s eta {eta:5.0f}s {extra}   ")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _load_f16(seq_dir):
    x, y = load_sequence(seq_dir)
    return x.astype(np.float16), y.astype(np.float16)


def build_arrays(sim_dir, out_prefix, jobs=1):
    """All sequences of an occ4d-sim set -> out_prefix_x.npy (S, IN_CH, NX, NY) float16 and
    out_prefix_y.npy (S, STEPS, 6, NX, NY) float16, memory-mapped; jobs worker processes encode
    (in order, so the arrays do not depend on jobs)."""
    names = sorted(d for d in os.listdir(sim_dir) if os.path.isfile(os.path.join(sim_dir, d, "manifest.json")))
    if not names:
        raise ValueError(f"no sequences (sub-directories with manifest.json) in {sim_dir}")
    X = np.lib.format.open_memmap(out_prefix + "_x.npy", "w+", np.float16, (len(names), IN_CH, NX, NY))
    Y = np.lib.format.open_memmap(out_prefix + "_y.npy", "w+", np.float16, (len(names), STEPS, 6, NX, NY))
    t0 = time.time()
    paths = [os.path.join(sim_dir, n) for n in names]
    if jobs > 1:
        import multiprocessing
        with multiprocessing.Pool(jobs) as pool:
            for i, (x, y) in enumerate(pool.imap(_load_f16, paths, chunksize=4)):
                X[i], Y[i] = x, y
                progress(i + 1, len(names), t0, "encoding " + names[i])
    else:
        for i, p in enumerate(paths):
            X[i], Y[i] = load_sequence(p)
            progress(i + 1, len(names), t0, "encoding " + names[i])
    X.flush()
    Y.flush()
    return len(names)
