#!/usr/bin/python3
"""PandaSet devkit scene -> occ4d's import format (docs/IMPORT.md, "PandaSet").

occ4d-import runs this for `--format pandaset` (or when auto-detection finds lidar/ and
annotations/) into a temporary directory; it also runs on its own:

    pandaset_to_occ4d.py /work/shared/data/pandaset-002 OUT_DIR [--sensor 0|1] [--quiet]

Input: lidar/NN.pkl.gz (sweeps, world frame, column d = which LiDAR), lidar/poses.json,
lidar/timestamps.json, annotations/cuboids/NN.pkl.gz (10 Hz boxes), annotations/semseg/NN.pkl.gz
(a class per point of each sweep). Every frame with a sweep becomes one frame_NN/ (NN = the
PandaSet frame number).

Frames written (all exact in PandaSet's world frame):
  - "LiDAR frame" = the *levelled* LiDAR frame: origin at the LiDAR position of poses.json, z up
    along the world's z, y along the LiDAR's forward (y) axis projected on the ground, x right.
    (The recorded LiDAR axes lean ~2 deg against the world's vertical; levelling keeps points and
    boxes exact in the world while box yaw stays a rotation about z.)
  - T_world_ego: yaw-only, x forward, origin on the road below the LiDAR (the LiDAR position
    lowered by the measured LiDAR height above the road).
  - T_ego_lidar: rotation from LiDAR axes (x right, y forward) to ego axes (x forward, y left),
    translation (0, 0, height).
The LiDAR height above the road is measured: the median height of the Road-class points (id 7)
of the chosen sensor 3..12 m from the LiDAR (horizontally), over all sweeps.

Errors: a message naming the file and the fault on stderr, exit 1; pandas missing: exit 3.
"""

import argparse
import gzip
import json
import math
import os
import pickle
import sys

try:
    import numpy as np
    import pandas  # noqa: F401  (the pickles hold pandas DataFrames)
except ImportError as e:  # pragma: no cover
    sys.stderr.write("occ4d-import: reading PandaSet needs numpy and pandas (%s): "
                     "install python3-pandas (tools/setup-debian.sh)\n" % e)
    sys.exit(3)

# occ4d's 17 classes (index 0 = noise: dropped).
CLASSES = ["noise", "barrier", "bicycle", "bus", "car", "construction_vehicle", "motorcycle",
           "pedestrian", "traffic_cone", "trailer", "truck", "driveable_surface", "other_flat",
           "sidewalk", "terrain", "manmade", "vegetation"]

# PandaSet's 42 semseg classes and cuboid labels (the same names) -> occ4d class ids.
# Keep in step with the table in docs/IMPORT.md.
TO_CLASS = {
    "Smoke": 0, "Exhaust": 0, "Spray or rain": 0, "Reflection": 0,
    "Vegetation": 16, "Ground": 14,
    "Road": 11, "Lane Line Marking": 11, "Stop Line Marking": 11, "Other Road Marking": 11,
    "Sidewalk": 13, "Driveway": 11,
    "Car": 4, "Pickup Truck": 10, "Medium-sized Truck": 10, "Semi-truck": 10, "Towed Object": 9,
    "Motorcycle": 6, "Other Vehicle - Construction Vehicle": 5, "Other Vehicle - Uncommon": 10,
    "Other Vehicle - Pedicab": 2, "Emergency Vehicle": 4, "Bus": 3,
    "Personal Mobility Device": 7, "Motorized Scooter": 6, "Bicycle": 2,
    "Train": 3, "Trolley": 3, "Tram / Subway": 3,
    "Pedestrian": 7, "Pedestrian with Object": 7,
    "Animals - Bird": 0, "Animals - Other": 0,
    "Pylons": 8, "Road Barriers": 1, "Signs": 15, "Cones": 8, "Construction Signs": 15,
    "Temporary Construction Barriers": 1, "Rolling Containers": 15,
    "Building": 15, "Other Static Object": 15,
}
ROAD_ID = 7  # PandaSet's "Road"
HEIGHT_RING = (3.0, 12.0)  # m from the LiDAR (horizontal) where road points give its height


class InputError(Exception):
    pass


def read_json(path):
    if not os.path.isfile(path):
        raise InputError("%s: missing" % path)
    try:
        with open(path) as f:
            return json.load(f)
    except ValueError as e:
        raise InputError("%s: not valid JSON: %s" % (path, e))


def read_frame(path, columns):
    if not os.path.isfile(path):
        raise InputError("%s: missing" % path)
    try:
        with gzip.open(path, "rb") as f:
            df = pickle.load(f)
    except Exception as e:  # noqa: BLE001  (any unpickling fault is the file's)
        raise InputError("%s: not a gzipped pickled pandas DataFrame (%s: %s)" % (path, type(e).__name__, e))
    missing = [c for c in columns if c not in getattr(df, "columns", [])]
    if missing:
        raise InputError("%s: lacks column(s) %s" % (path, ", ".join(missing)))
    return df


def quat_to_matrix(w, x, y, z):
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if abs(n - 1.0) > 1e-3:
        raise ValueError("heading is not a unit quaternion (norm %g)" % n)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def yaw_quat(yaw):
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def read_poses(root):
    path = os.path.join(root, "lidar", "poses.json")
    poses = read_json(path)
    if not isinstance(poses, list) or not poses:
        raise InputError("%s: must be a non-empty list of {position, heading}" % path)
    out = []
    for i, p in enumerate(poses):
        try:
            pos = np.array([float(p["position"][a]) for a in "xyz"])
            R = quat_to_matrix(*(float(p["heading"][a]) for a in "wxyz"))
        except (KeyError, TypeError, ValueError) as e:
            raise InputError("%s: pose %d: needs position {x, y, z} and heading {w, x, y, z} (%s)" % (path, i, e))
        if not np.all(np.isfinite(pos)):
            raise InputError("%s: pose %d: position is not finite" % (path, i))
        out.append((pos, R))
    return out


def convert(root, out, sensor=0, quiet=False):
    root = os.path.abspath(root)
    lidar_dir = os.path.join(root, "lidar")
    if not os.path.isdir(lidar_dir):
        raise InputError("%s: missing (a PandaSet scene holds lidar/ and annotations/)" % lidar_dir)
    poses = read_poses(root)
    ts_path = os.path.join(lidar_dir, "timestamps.json")
    stamps = read_json(ts_path)
    if not isinstance(stamps, list) or len(stamps) != len(poses):
        raise InputError("%s: must list one time per pose (%d poses in poses.json), has %s" %
                         (ts_path, len(poses), len(stamps) if isinstance(stamps, list) else "no list"))
    sweeps = sorted(int(f[:-7]) for f in os.listdir(lidar_dir) if f.endswith(".pkl.gz") and f[:-7].isdigit())
    if not sweeps:
        raise InputError("%s: holds no sweeps (NN.pkl.gz)" % lidar_dir)
    for k in sweeps:
        if k >= len(poses):
            raise InputError("%s: sweep %02d has no pose (poses.json lists %d)" % (lidar_dir, k, len(poses)))
    classes_path = os.path.join(root, "annotations", "semseg", "classes.json")
    names = read_json(classes_path)
    try:
        id_to_class = {int(i): TO_CLASS[n] for i, n in names.items()}
    except (KeyError, ValueError, AttributeError) as e:
        raise InputError("%s: not PandaSet's class list (unknown entry %s)" % (classes_path, e))
    lut = np.zeros(max(id_to_class) + 1, np.uint8)
    for i, c in id_to_class.items():
        lut[i] = c

    # Sweeps, their classes, and the LiDAR height above the road.
    frames = []
    road_heights = []
    counts = {"points": 0, "other_sensor": 0, "noise": 0}
    for k in sweeps:
        sp = os.path.join(lidar_dir, "%02d.pkl.gz" % k)
        mp = os.path.join(root, "annotations", "semseg", "%02d.pkl.gz" % k)
        s = read_frame(sp, ["x", "y", "z", "i", "d"])
        m = read_frame(mp, ["class"])
        if len(m) != len(s):
            raise InputError("%s: has %d rows but %s has %d points" % (mp, len(m), sp, len(s)))
        pos, R = poses[k]
        fwd = R[:, 1]  # the LiDAR's forward axis in the world
        heading = math.atan2(fwd[1], fwd[0])  # ego yaw (x forward)
        yaw_l = heading - math.pi / 2  # levelled LiDAR frame: x right, y forward
        c, sn = math.cos(yaw_l), math.sin(yaw_l)
        R_wl = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
        keep = s["d"].to_numpy() == sensor
        xyz = s[["x", "y", "z"]].to_numpy(np.float64)[keep]
        if not np.all(np.isfinite(xyz)):
            raise InputError("%s: holds points that are not finite" % sp)
        ids = m["class"].to_numpy()[keep]
        if ids.size and (ids.min() < 0 or ids.max() >= len(lut)):
            raise InputError("%s: class ids outside 0..%d (%s)" % (mp, len(lut) - 1, classes_path))
        local = (xyz - pos) @ R_wl  # = R_wl^T (p - pos)
        labels = lut[ids]
        r = np.hypot(local[:, 0], local[:, 1])
        ring = (ids == ROAD_ID) & (r > HEIGHT_RING[0]) & (r < HEIGHT_RING[1])
        road_heights.append(-local[ring, 2])
        counts["points"] += int(keep.sum())
        counts["other_sensor"] += int((~keep).sum())
        counts["noise"] += int((labels == 0).sum())
        pts = np.concatenate([local, s["i"].to_numpy(np.float64)[keep, None]], axis=1).astype(np.float32)
        frames.append({"k": k, "pos": pos, "heading": heading, "R_wl": R_wl, "points": pts, "labels": labels,
                       "tilt_deg": math.degrees(math.acos(max(-1.0, min(1.0, R[2, 2]))))})
    heights = np.concatenate(road_heights)
    if heights.size < 100:
        raise InputError("%s: too few Road points (%d) within %g..%g m of the LiDAR to measure its height "
                         "above the road" % (root, heights.size, *HEIGHT_RING))
    height = float(np.median(heights))

    # Boxes of every written frame: keep sensor_id -1 and 0 (1 duplicates 0).
    instance_of = {}
    box_counts = {"read": 0, "duplicates": 0, "unmapped": 0}
    os.makedirs(out, exist_ok=True)
    seq_frames = []
    for f in frames:
        k = f["k"]
        cp = os.path.join(root, "annotations", "cuboids", "%02d.pkl.gz" % k)
        cols = ["uuid", "label", "yaw", "position.x", "position.y", "position.z",
                "dimensions.x", "dimensions.y", "dimensions.z", "cuboids.sensor_id"]
        cub = read_frame(cp, cols)
        box_counts["read"] += len(cub)
        sid = cub["cuboids.sensor_id"].to_numpy()
        cub = cub[(sid == -1) | (sid == 0)]
        box_counts["duplicates"] += int(((sid != -1) & (sid != 0)).sum())
        inst_seen = set()
        rows, cls, inst = [], [], []
        centres = cub[["position.x", "position.y", "position.z"]].to_numpy(np.float64)
        sizes = cub[["dimensions.x", "dimensions.y", "dimensions.z"]].to_numpy(np.float64)
        yaws = cub["yaw"].to_numpy(np.float64)
        for label, uuid, centre, dims, yaw in zip(cub["label"], cub["uuid"], centres, sizes, yaws):
            if label not in TO_CLASS:
                raise InputError("%s: unknown cuboid label %r (add it to TO_CLASS)" % (cp, label))
            cid = TO_CLASS[label]
            if cid == 0:
                box_counts["unmapped"] += 1
                continue
            if not (np.all(np.isfinite(centre)) and np.all(np.isfinite(dims)) and math.isfinite(yaw)):
                raise InputError("%s: box %s holds a value that is not finite" % (cp, uuid))
            if not np.all(dims > 0):
                raise InputError("%s: box %s has a size that is not positive" % (cp, uuid))
            if uuid in inst_seen:
                raise InputError("%s: box %s is listed twice for the kept sensors" % (cp, uuid))
            c = (centre - f["pos"]) @ f["R_wl"]
            w, l, h = dims
            # PandaSet's yaw turns the box's x (width) axis from the world's x; in the levelled
            # LiDAR frame the same box turns by yaw minus the frame's own yaw.
            rows.append([c[0], c[1], c[2] - h / 2, w, l, h, wrap(yaw - (f["heading"] - math.pi / 2))])
            cls.append(cid)
            inst.append(instance_of.setdefault(uuid, len(instance_of) + 1))
            inst_seen.add(uuid)
        d = "frame_%02d" % k
        os.makedirs(os.path.join(out, d), exist_ok=True)
        np.save(os.path.join(out, d, "points.npy"), f["points"])
        np.save(os.path.join(out, d, "labels.npy"), f["labels"])
        np.save(os.path.join(out, d, "boxes.npy"), np.array(rows, np.float32).reshape(-1, 7))
        np.save(os.path.join(out, d, "box_class.npy"), np.array(cls, np.uint8))
        np.save(os.path.join(out, d, "box_instance.npy"), np.array(inst, np.int32))
        ego_t = f["pos"] - np.array([0.0, 0.0, height])
        seq_frames.append({
            "dir": d, "timestamp_us": int(round(float(stamps[k]) * 1e6)),
            "T_world_ego": {"rotation_wxyz": yaw_quat(f["heading"]), "translation": [float(v) for v in ego_t]},
            "T_ego_lidar": {"rotation_wxyz": yaw_quat(-math.pi / 2), "translation": [0.0, 0.0, height]},
            "points": int(len(f["points"])), "boxes": len(rows)})
    tilt = max(f["tilt_deg"] for f in frames)
    manifest = {
        "classes": CLASSES,
        "source": {"format": "pandaset", "root": root, "sensor": sensor,
                   "lidar_height_above_road_m": height,
                   "lidar_height_measured_from": "median height of %d Road points %g..%g m from the LiDAR" %
                                                 (heights.size, *HEIGHT_RING),
                   "lidar_tilt_deg_max": round(tilt, 3)},
        "frames": seq_frames,
    }
    with open(os.path.join(out, "sequence.json"), "w") as fp:
        json.dump(manifest, fp, indent=1)
        fp.write("\n")
    if not quiet:
        print("occ4d-import: PandaSet %s: %d sweeps (frames %02d..%02d), sensor %d (%s): %d points (%d of the "
              "other LiDAR left out, %d noise); %d boxes kept of %d (%d second-LiDAR duplicates, %d of unmapped "
              "classes dropped), %d instances; LiDAR %.3f m above the road (median of %d Road points %g-%g m "
              "away), axes tilted up to %.1f deg (levelled)" %
              (root, len(frames), frames[0]["k"], frames[-1]["k"], sensor,
               "360 deg Pandar64" if sensor == 0 else "forward PandarGT", counts["points"],
               counts["other_sensor"], counts["noise"], sum(fr["boxes"] for fr in seq_frames), box_counts["read"], box_counts["duplicates"],
               box_counts["unmapped"], len(instance_of), height, heights.size, HEIGHT_RING[0],
               HEIGHT_RING[1], tilt))
    return manifest


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("input", help="a PandaSet scene directory (lidar/, annotations/)")
    ap.add_argument("out", help="output directory (occ4d's import format)")
    ap.add_argument("--sensor", type=int, choices=(0, 1), default=0,
                    help="0 = the 360 deg Pandar64 (default), 1 = the forward PandarGT")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    try:
        convert(a.input, a.out, a.sensor, a.quiet)
    except InputError as e:
        sys.stderr.write("occ4d-import: %s\n" % e)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
