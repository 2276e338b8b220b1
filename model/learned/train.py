#!/usr/bin/python3
"""Trains occ4d's learned world model on occ4d-sim sets and exports it to ONNX.

One command (seeded, reproducible up to floating-point summation order on one machine):

  nice -n 10 /usr/bin/python3 model/learned/train.py --sim build/tools/sim/occ4d-sim

generates the training sets (seed --train-seed, the default traffic mix, and seed --slow-seed, slow
queueing traffic; optionally seed --real-span-seed, occ4d-sim --traffic real-span) and the
model-selection set (--val-seed) with the simulator's observation model into --work (--sensors:
sequence i of a set observed by the (i mod n)-th sensor, e.g. voxel,nuscenes32-rays,pandar64-rays
for the ray-cast LiDAR sweeps; --val-sensors likewise), encodes them, trains for --steps on random
crops with
a progress bar, keeps the step with the best validation movable IoU and writes --out (ONNX) and
the same weights as a PyTorch state dict next to it (.pt). Held-out evaluation seeds are not used
here (MODEL_CARD.md names them)."""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from occ4d_learned_data import build_arrays, progress  # noqa: E402
from occ4d_learned_net import FRAMES, IN_CH, NX, NY, PER_FRAME, STEPS, WorldNet  # noqa: E402


# The slow-traffic training set (--slow-count): vehicles and cyclists at a fraction of their
# speeds, fewer of them, more parked cars and pedestrians -- mostly still scenes like the real
# nuScenes sequence, which the default mix (6-14 m/s traffic) does not contain.
def slow_args(scale):
    return ["--traffic-speed-scale", str(scale), "--min-vehicles", "2", "--max-vehicles", "8",
            "--max-parked", "12", "--max-pedestrians", "12"]


def generate(sim, out, seed, count, jobs, extra=(), sensors=("voxel",)):
    """occ4d-sim set of count sequences of seed into out. With one sensor, one occ4d-sim run (the
    voxel default passes no --sensor, so the sets are those of before); with several, sequence i is
    drawn with sensors[i % len(sensors)] (the way occ4d-plan-data's --sensor does it): one
    occ4d-sim run per sequence (--first i -n 1, jobs at a time), so sequence i is still drawn from
    Rng(seed, i) only and the set does not depend on jobs."""
    sensors = list(sensors)
    meta = os.path.join(out, "dataset.json")
    if os.path.isfile(meta):
        d = json.load(open(meta))
        if d.get("seed") == seed and d.get("count") == count and d.get("sensors", ["voxel"]) == sensors \
                and d.get("extra", list(extra)) == list(extra):
            print(f"reusing {out} (seed {seed}, {count} sequences, sensors {','.join(sensors)})", file=sys.stderr)
            return
    if len(sensors) == 1:
        sensor = [] if sensors[0] == "voxel" else ["--sensor", sensors[0]]
        subprocess.run([sim, "-o", out, "-n", str(count), "--seed", str(seed), "-j", str(jobs), "-f", *sensor,
                        *extra], check=True)
        if sensors[0] != "voxel":
            d = json.load(open(meta))
            d.update(sensors=sensors, extra=list(extra))
            json.dump(d, open(meta, "w"), indent=1)
        return
    import shutil
    from concurrent.futures import ThreadPoolExecutor
    os.makedirs(out, exist_ok=True)

    def one(i):
        part = os.path.join(out, f".part_{i:05d}")
        subprocess.run([sim, "-o", part, "-n", "1", "--first", str(i), "--seed", str(seed), "-j", "1", "-q", "-f",
                        "--sensor", sensors[i % len(sensors)], *extra], check=True)
        dst = os.path.join(out, f"seq_{i:05d}")
        if os.path.isdir(dst):
            shutil.rmtree(dst)
        os.rename(os.path.join(part, f"seq_{i:05d}"), dst)
        shutil.rmtree(part)

    t0 = time.time()
    with ThreadPoolExecutor(max(1, jobs)) as pool:
        for k, _ in enumerate(pool.map(one, range(count))):
            progress(k + 1, count, t0, f"occ4d-sim seed {seed} ({','.join(sensors)})")
    json.dump({"format": "occ4d-sim-dataset/1", "seed": seed, "count": count, "sensors": sensors,
               "extra": list(extra), "sequences": [{"name": f"seq_{i:05d}", "sensor": sensors[i % len(sensors)]}
                                                   for i in range(count)]}, open(meta, "w"), indent=1)


def flip_y(x, y):
    """Mirror left/right: y index reversed, y components of flow and of the action negated."""
    x = torch.flip(x, [-1])
    y = torch.flip(y, [-1])
    x = x.clone()
    y = y.clone()
    for k in range(FRAMES):
        x[:, k * PER_FRAME + 4] *= -1
    for j in range(STEPS):
        x[:, FRAMES * PER_FRAME + 2 * j + 1] *= -1
    y[:, :, 4] *= -1
    return x, y


def widen_target(y):
    """--target inflated: a column is movable where the fine or the inflated (box-filled, Cam4DOcc)
    ground truth has movable voxels (channel 5, where the inflated flow is). y (..., STEPS, 6, H, W)."""
    y[..., 0, :, :] = np.maximum(y[..., 0, :, :], y[..., 5, :, :]) if isinstance(y, np.ndarray) else \
        torch.maximum(y[..., 0, :, :], y[..., 5, :, :])
    return y


def sparsify(x, rng, ox, oy, keep_lo, keep_hi, range_p):
    """Input-density augmentation, in place on one sample (IN_CH, c, c) whose crop starts at
    column (ox, oy): every observed frame keeps its own random fraction U(keep_lo, keep_hi) of the
    columns (all eight channels of a dropped column are zeroed), and with probability range_p the
    columns farther than U(20, 50) m from the ego are dropped in every frame. A real LiDAR sweep
    holds about a tenth of the voxels of a simulated frame (MODEL_CARD.md); the action planes are
    untouched."""
    c = x.shape[-1]
    keep = rng.uniform(keep_lo, keep_hi)
    far = None
    if rng.random() < range_p:
        r = rng.uniform(20.0, 50.0)
        ix = (np.arange(ox, ox + c) + 0.5 - NX / 2) * 0.512
        iy = (np.arange(oy, oy + c) + 0.5 - NY / 2) * 0.512
        far = torch.from_numpy(ix[:, None] ** 2 + iy[None, :] ** 2 > r * r)
    for k in range(FRAMES):
        drop = torch.from_numpy(rng.random((c, c)) >= keep)
        if far is not None:
            drop |= far
        x[k * PER_FRAME:(k + 1) * PER_FRAME, drop] = 0.0


PROB_CHANNELS = [k * PER_FRAME + c for k in range(FRAMES) for c in (0, 5, 6, 7)]


def saturate(x):
    """Probability augmentation, in place on (..., IN_CH, H, W): every observed voxel's probability
    becomes 1 (the movable and static probability channels of every frame; 0 stays 0). The
    simulator's observation model gives voxels probabilities of about 0.65-0.9; a real LiDAR sweep
    imported by occ4d-import lists its returns with probability 1."""
    for ch in PROB_CHANNELS:
        x[..., ch, :, :] = (x[..., ch, :, :] > 0).to(x.dtype) if torch.is_tensor(x) else \
            (x[..., ch, :, :] > 0).astype(x.dtype)
    return x


def loss_fn(out, tgt, pos_weight=3.0, iou_weight=0.0):
    """out (B, STEPS*5, H, W) logits/regressions, tgt (B, STEPS, 6, H, W). Movable columns are
    under 1 % of the grid, so the cross-entropy weighs them by pos_weight and, with iou_weight,
    a soft IoU term over the batch (what the evaluation scores) is added."""
    B, _, H, W = out.shape
    o = out.view(B, STEPS, 5, H, W)
    mov, top, bot, fx, fy, fv = (tgt[:, :, k] for k in range(6))
    bce = F.binary_cross_entropy_with_logits(o[:, :, 0], mov, pos_weight=torch.tensor(pos_weight))
    if iou_weight > 0:
        p = torch.sigmoid(o[:, :, 0])
        inter = (p * mov).sum()
        bce = bce + iou_weight * (1.0 - inter / (p.sum() + mov.sum() - inter).clamp(min=1.0))
    # heights where the fine ground truth has movable voxels (top > 0; the same columns as mov
    # unless --target inflated widened mov)
    hm = (top > 0).float()
    m = hm.sum().clamp(min=1.0)
    hgt = ((o[:, :, 3] - top).abs() * hm).sum() / m + ((o[:, :, 4] - bot).abs() * hm).sum() / m
    v = fv.sum().clamp(min=1.0)
    flow = (((o[:, :, 1] - fx).abs() + (o[:, :, 2] - fy).abs()) * fv).sum() / v
    return bce + hgt + flow, (bce.item(), hgt.item(), flow.item())


# occ4d-forecast-eval scores forecast voxels of probability >= 0.5 (its --threshold), so the
# selection metric counts a column at p >= 0.5, logit >= 0.
SCORE_LOGIT = 0.0


@torch.no_grad()
def validate(net, X, Y):
    """Movable-column IoU over every future step of the set, full frames, at p >= 0.5 (what the
    evaluation scores)."""
    net.eval()
    inter = union = 0.0
    for i in range(len(X)):
        x = torch.from_numpy(np.asarray(X[i], np.float32))[None]
        y = torch.from_numpy(np.asarray(Y[i], np.float32))[None]
        o = net(x).view(1, STEPS, 5, NX, NY)
        p = o[:, :, 0] >= SCORE_LOGIT
        g = y[:, :, 0] > 0.5
        inter += (p & g).sum().item()
        union += (p | g).sum().item()
    net.train()
    return inter / max(union, 1.0)


def static_baseline(X, Y):
    """The same IoU for repeating the present's observed movable columns (p >= 0.5) at every
    future step: the floor a trained network must clear."""
    inter = union = 0.0
    for i in range(len(X)):
        p = np.asarray(X[i, (FRAMES - 1) * PER_FRAME], np.float32) >= 0.5
        g = np.asarray(Y[i, :, 0], np.float32) > 0.5
        inter += (p[None] & g).sum()
        union += (p[None] | g).sum()
    return float(inter / max(union, 1.0))


def crop_origin(rng, y, c, focus):
    """Crop origin: with probability focus centred (with jitter) on a random future movable
    column, so that the rare movers are seen often; otherwise uniform over the grid."""
    if focus > 0 and rng.random() < focus:
        cols = np.argwhere(np.asarray(y[STEPS - 1, 0]) > 0.5)
        if len(cols):
            cx, cy = cols[rng.integers(0, len(cols))] + rng.integers(-c // 4, c // 4 + 1, 2)
            return int(np.clip(cx - c // 2, 0, NX - c)), int(np.clip(cy - c // 2, 0, NY - c))
    return int(rng.integers(0, NX - c + 1)), int(rng.integers(0, NY - c + 1))


def export(net, path):
    net.eval()
    x = torch.zeros(1, IN_CH, NX, NY)
    torch.onnx.export(net, x, path, opset_version=11, input_names=["bev"], output_names=["future"])
    torch.save(net.state_dict(), os.path.splitext(path)[0] + ".pt")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim", default="build/tools/sim/occ4d-sim", help="occ4d-sim binary")
    ap.add_argument("--work", default="/tmp/occ4d-learned", help="where sets and encoded arrays go (never committed)")
    ap.add_argument("--train-seed", type=int, default=101)
    ap.add_argument("--train-count", type=int, default=600)
    ap.add_argument("--val-seed", type=int, default=102)
    ap.add_argument("--val-count", type=int, default=24)
    ap.add_argument("--steps", type=int, default=12000)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--crop", type=int, default=64, help="training crop (columns); 0 = whole grid")
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--seed", type=int, default=0, help="torch / crop sampling seed")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1 leaves a core to others)")
    ap.add_argument("--pos-weight", type=float, default=10.0, help="cross-entropy weight of movable columns")
    ap.add_argument("--iou-weight", type=float, default=1.0, help="weight of the soft-IoU loss on movable columns")
    ap.add_argument("--focus", type=float, default=0.5,
                    help="fraction of crops centred on a future movable column (0 = uniform crops)")
    ap.add_argument("--sparse", type=float, default=0.0,
                    help="fraction of training samples whose observed columns are thinned (sparsify(); 0 = off)")
    ap.add_argument("--sparse-keep", type=float, nargs=2, default=(0.08, 0.6), metavar=("LO", "HI"),
                    help="a thinned frame keeps a fraction U(LO, HI) of its columns")
    ap.add_argument("--sparse-range", type=float, default=0.5,
                    help="probability that a thinned sample also loses the columns beyond U(20, 50) m")
    ap.add_argument("--prob-one", type=float, default=0.0,
                    help="fraction of training samples whose observed probabilities are all set to 1 (saturate())")
    ap.add_argument("--target", choices=("fine", "inflated"), default="fine",
                    help="movable-column target: the fine voxels, or fine + inflated (box-filled) ones")
    ap.add_argument("--slow-count", type=int, default=200,
                    help="also train on this many sequences of slow, queueing traffic (seed --slow-seed)")
    ap.add_argument("--slow-seed", type=int, default=103)
    ap.add_argument("--slow-scale", type=float, default=0.15,
                    help="occ4d-sim --traffic-speed-scale of the slow-traffic set")
    ap.add_argument("--sensors", default="voxel",
                    help="occ4d-sim --sensor of the training sets' sequences, comma-separated: sequence i of each "
                         "set uses the (i mod n)-th (e.g. voxel,nuscenes32-rays,pandar64-rays)")
    ap.add_argument("--val-sensors", default=None, help="the same for the validation set (default: --sensors)")
    ap.add_argument("--real-span-count", type=int, default=0,
                    help="also train on this many sequences of occ4d-sim --traffic real-span (seed --real-span-seed)")
    ap.add_argument("--real-span-seed", type=int, default=104)
    ap.add_argument("--val-every", type=int, default=500)
    ap.add_argument("--max-minutes", type=float, default=0.0,
                    help="stop after this much training time (0 = no cap); the summary names the steps done")
    ap.add_argument("--jobs", type=int, default=2, help="occ4d-sim worker threads and encoder processes")
    ap.add_argument("--out", default=os.path.join(here, "learned.onnx"))
    ap.add_argument("--log", default=None, help="write a JSON summary (losses, validation, time) here")
    a = ap.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    os.makedirs(a.work, exist_ok=True)
    t_start = time.time()
    sets = {}
    sensors = a.sensors.split(",")
    val_sensors = (a.val_sensors or a.sensors).split(",")
    plan = [("train", a.train_seed, a.train_count, (), sensors), ("val", a.val_seed, a.val_count, (), val_sensors)]
    if a.slow_count > 0:
        plan.append((f"slow{a.slow_scale:g}", a.slow_seed, a.slow_count, slow_args(a.slow_scale), sensors))
    if a.real_span_count > 0:
        plan.append(("realspan", a.real_span_seed, a.real_span_count, ("--traffic", "real-span"), sensors))
    for name, seed, count, extra, sens in plan:
        # dataset.json records the sensors: a set drawn with other sensors is not reused (it is redrawn)
        d = os.path.join(a.work, f"{name}_seed{seed}_n{count}")
        generate(a.sim, d, seed, count, a.jobs, extra, sens)
        prefix = d + "_enc"
        if not (os.path.isfile(prefix + "_x.npy") and os.path.isfile(prefix + "_y.npy")):
            build_arrays(d, prefix, a.jobs)
        sets[name] = (np.load(prefix + "_x.npy", mmap_mode="r"), np.load(prefix + "_y.npy", mmap_mode="r"))
    Xt, Yt = sets["train"]
    if a.slow_count > 0:
        # One array for the sampler: the slow set is drawn from in proportion to its size.
        Xs, Ys = sets[f"slow{a.slow_scale:g}"]
        Xt, Yt = np.concatenate([Xt, Xs]), np.concatenate([Yt, Ys])
    if a.real_span_count > 0:
        Xr, Yr = sets["realspan"]
        Xt, Yt = np.concatenate([Xt, Xr]), np.concatenate([Yt, Yr])
    Xv, Yv = sets["val"]
    if a.target == "inflated":
        Yv = widen_target(np.asarray(Yv, np.float32).copy())
    t_data = time.time() - t_start
    static_iou = static_baseline(Xv, Yv)
    sys.stderr.write(f"validation movable IoU of the present repeated (static): {100 * static_iou:.2f} %\n")

    # The same thinning on a fixed copy of the validation set (seed --seed + 1): logged beside the
    # validation IoU, a model-selection-side proxy for sparse real sweeps (never the real data).
    Xv_sparse = None
    if a.sparse > 0:
        vr = np.random.default_rng(a.seed + 1)
        Xv_sparse = np.asarray(Xv, np.float32).copy()
        for i in range(len(Xv_sparse)):
            xi = torch.from_numpy(Xv_sparse[i])
            sparsify(xi, vr, 0, 0, *a.sparse_keep, a.sparse_range)
        sys.stderr.write(f"sparse validation: static {100 * static_baseline(Xv_sparse, Yv):.2f} %\n")

    Xv_one = saturate(np.asarray(Xv, np.float32).copy()) if a.prob_one > 0 else None

    net = WorldNet()
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=a.lr, total_steps=a.steps, pct_start=0.05)
    best, best_step, history = -1.0, -1, []
    t0 = time.time()
    ema = None
    for step in range(1, a.steps + 1):
        idx = rng.integers(0, len(Xt), a.batch)
        c = a.crop if 0 < a.crop < NX else NX
        xs, ys, origins = [], [], []
        for i in idx:
            ox, oy = crop_origin(rng, Yt[i], c, a.focus) if c < NX else (0, 0)
            origins.append((ox, oy))
            xs.append(np.asarray(Xt[i, :, ox:ox + c, oy:oy + c], np.float32))
            ys.append(np.asarray(Yt[i, :, :, ox:ox + c, oy:oy + c], np.float32))
        x, y = torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys))
        if a.target == "inflated":
            y = widen_target(y)
        if a.prob_one > 0:
            for b in range(len(x)):
                if rng.random() < a.prob_one:
                    saturate(x[b])
        if a.sparse > 0:
            for b, (ox, oy) in enumerate(origins):
                if rng.random() < a.sparse:
                    sparsify(x[b], rng, ox, oy, *a.sparse_keep, a.sparse_range)
        if rng.random() < 0.5:
            x, y = flip_y(x, y)
        loss, parts = loss_fn(net(x), y, a.pos_weight, a.iou_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        capped = a.max_minutes > 0 and time.time() - t0 > 60.0 * a.max_minutes
        ema = loss.item() if ema is None else 0.98 * ema + 0.02 * loss.item()
        if step % 10 == 0 or step == a.steps:
            progress(step, a.steps, t0, f"loss {ema:.4f} (movable {parts[0]:.3f} height {parts[1]:.3f} flow {parts[2]:.3f})")
        if step % a.val_every == 0 or step == a.steps or capped:
            iou = validate(net, Xv, Yv)
            history.append({"step": step, "loss": ema, "val_movable_iou": iou, "s": time.time() - t0})
            msg = f"\nstep {step}: validation movable IoU {100 * iou:.2f} %"
            if Xv_sparse is not None:
                history[-1]["val_sparse_movable_iou"] = validate(net, Xv_sparse, Yv)
                msg += f", thinned {100 * history[-1]['val_sparse_movable_iou']:.2f} %"
            if Xv_one is not None:
                history[-1]["val_prob_one_movable_iou"] = validate(net, Xv_one, Yv)
                msg += f", probabilities 1: {100 * history[-1]['val_prob_one_movable_iou']:.2f} %"
            sys.stderr.write(msg + "\n")
            if iou > best:
                best, best_step = iou, step
                export(net, a.out)
        if capped:
            sys.stderr.write(f"time cap of {a.max_minutes} min reached after step {step}\n")
            break
    steps_done = step
    summary = {"train_seed": a.train_seed, "train_count": a.train_count, "val_seed": a.val_seed,
               "val_count": a.val_count, "steps": a.steps, "steps_done": steps_done, "batch": a.batch, "crop": a.crop, "lr": a.lr,
               "seed": a.seed, "threads": a.threads, "pos_weight": a.pos_weight, "iou_weight": a.iou_weight,
               "focus": a.focus, "target": a.target, "prob_one": a.prob_one,
               "sensors": sensors, "val_sensors": val_sensors,
               "real_span_count": a.real_span_count, "real_span_seed": a.real_span_seed, "slow_count": a.slow_count, "slow_seed": a.slow_seed, "slow_scale": a.slow_scale, "sparse": a.sparse, "sparse_keep": list(a.sparse_keep), "sparse_range": a.sparse_range,
               "val_static_movable_iou": static_iou, "best_step": best_step, "best_val_movable_iou": best,
               "data_s": t_data, "train_s": time.time() - t0, "history": history,
               "parameters": sum(p.numel() for p in net.parameters())}
    print(json.dumps(summary, indent=1))
    if a.log:
        json.dump(summary, open(a.log, "w"), indent=1)


if __name__ == "__main__":
    main()
