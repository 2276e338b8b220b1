"""Loads an occ4d-sim sequence with numpy and checks it against its manifest; then writes an .npz
with numpy (np.savez, ZIP64 members) for the C++ reader to read back.
Usage: check_npz.py SEQUENCE_DIR OUT_NPZ"""
import json
import os
import sys

import numpy as np


def fail(msg):
    print("check_npz: " + msg, file=sys.stderr)
    sys.exit(1)


seq, out = sys.argv[1], sys.argv[2]
m = json.load(open(os.path.join(seq, "manifest.json")))
dims = np.array(m["grid"]["dims"])
if len(m["frames"]) != m["history"] + 1 + m["future"]:
    fail("frame count")
for f in m["frames"]:
    z = np.load(os.path.join(seq, f["file"]))
    sem, seg, ins, flow = z["semantics"], z["segmentation"], z["instance"], z["flow"]
    if sem.dtype != np.int32 or seg.dtype != np.int32 or ins.dtype != np.int32 or flow.dtype != np.float32:
        fail("dtypes %s %s %s %s" % (sem.dtype, seg.dtype, ins.dtype, flow.dtype))
    if sem.shape != (f["voxels"], 4) or seg.shape != (f["movable_voxels"], 4) or ins.shape != seg.shape or flow.shape != (seg.shape[0], 6):
        fail("shapes in %s: %s %s %s %s" % (f["file"], sem.shape, seg.shape, ins.shape, flow.shape))
    if (sem[:, :3] < 0).any() or (sem[:, :3] >= dims).any():
        fail("cell outside the grid")
    if not ((sem[:, 3] >= 1) & (sem[:, 3] <= 16)).all():
        fail("semantic label outside 1..16")
    if not np.isin(seg[:, 3], [2, 3, 4, 5, 6, 7, 9, 10]).all():
        fail("inflated label not movable")
    if not (ins[:, 3] > 0).all() or not (ins[:, :3] == seg[:, :3]).all() or not (flow[:, :3] == seg[:, :3]).all():
        fail("instance/flow rows do not line up with segmentation")
    lin = np.ravel_multi_index(sem[:, :3].T, dims)
    if not (np.diff(lin) > 0).all():
        fail("semantics not sorted by C-order index")
    if "observed" in f:
        o = np.load(os.path.join(seq, f["observed"]))
        if o["semantics"].shape[0] != o["probability"].shape[0] or o["flow"].shape[1] != 6:
            fail("observed shapes")
        if not ((o["probability"] > 0) & (o["probability"] <= 1)).all():
            fail("observed probability outside (0, 1]")
if len(m["ego_trajectory"]) != m["future"] or m["command"] not in ("left", "forward", "right"):
    fail("trajectory/command")
np.savez(out,
         semantics=np.array([[1, 2, 3, 4], [5, 6, 7, 11]], dtype=np.int64),
         probability=np.array([0.25, 0.75], dtype=np.float64),
         flow=np.arange(12, dtype=np.float32).reshape(2, 6))
print("ok")
