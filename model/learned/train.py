#!/usr/bin/python3
"""Trains occ4d's learned world model on occ4d-sim sets and exports it to ONNX.

One command (seeded, reproducible up to floating-point summation order on one machine):

  nice -n 19 /usr/bin/python3 model/learned/train.py --sim build/tools/sim/occ4d-sim

generates the training set (seed --train-seed) and the model-selection set (--val-seed) with the
simulator's observation model into --work, encodes them, trains for --steps on random crops with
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


def generate(sim, out, seed, count, jobs):
    if os.path.isfile(os.path.join(out, "dataset.json")):
        d = json.load(open(os.path.join(out, "dataset.json")))
        if d.get("seed") == seed and d.get("count") == count:
            print(f"reusing {out} (seed {seed}, {count} sequences)", file=sys.stderr)
            return
    subprocess.run([sim, "-o", out, "-n", str(count), "--seed", str(seed), "-j", str(jobs), "-f"], check=True)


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


def loss_fn(out, tgt):
    """out (B, STEPS*5, H, W) logits/regressions, tgt (B, STEPS, 6, H, W)."""
    B, _, H, W = out.shape
    o = out.view(B, STEPS, 5, H, W)
    mov, top, bot, fx, fy, fv = (tgt[:, :, k] for k in range(6))
    bce = F.binary_cross_entropy_with_logits(o[:, :, 0], mov, pos_weight=torch.tensor(3.0))
    m = mov.sum().clamp(min=1.0)
    hgt = ((o[:, :, 3] - top).abs() * mov).sum() / m + ((o[:, :, 4] - bot).abs() * mov).sum() / m
    v = fv.sum().clamp(min=1.0)
    flow = (((o[:, :, 1] - fx).abs() + (o[:, :, 2] - fy).abs()) * fv).sum() / v
    return bce + hgt + flow, (bce.item(), hgt.item(), flow.item())


@torch.no_grad()
def validate(net, X, Y):
    """Movable-column IoU (threshold 0.5) over every future step of the set, full frames."""
    net.eval()
    inter = union = 0.0
    for i in range(len(X)):
        x = torch.from_numpy(np.asarray(X[i], np.float32))[None]
        y = torch.from_numpy(np.asarray(Y[i], np.float32))[None]
        o = net(x).view(1, STEPS, 5, NX, NY)
        p = o[:, :, 0] > 0
        g = y[:, :, 0] > 0.5
        inter += (p & g).sum().item()
        union += (p | g).sum().item()
    net.train()
    return inter / max(union, 1.0)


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
    ap.add_argument("--train-count", type=int, default=400)
    ap.add_argument("--val-seed", type=int, default=102)
    ap.add_argument("--val-count", type=int, default=24)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--crop", type=int, default=128, help="training crop (columns); 0 = whole grid")
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--seed", type=int, default=0, help="torch / crop sampling seed")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--val-every", type=int, default=250)
    ap.add_argument("--max-minutes", type=float, default=0.0,
                    help="stop after this much training time (0 = no cap); the summary names the steps done")
    ap.add_argument("--jobs", type=int, default=2, help="occ4d-sim worker threads")
    ap.add_argument("--out", default=os.path.join(here, "learned.onnx"))
    ap.add_argument("--log", default=None, help="write a JSON summary (losses, validation, time) here")
    a = ap.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    os.makedirs(a.work, exist_ok=True)
    t_start = time.time()
    sets = {}
    for name, seed, count in (("train", a.train_seed, a.train_count), ("val", a.val_seed, a.val_count)):
        d = os.path.join(a.work, f"{name}_seed{seed}_n{count}")
        generate(a.sim, d, seed, count, a.jobs)
        prefix = d + "_enc"
        if not (os.path.isfile(prefix + "_x.npy") and os.path.isfile(prefix + "_y.npy")):
            build_arrays(d, prefix)
        sets[name] = (np.load(prefix + "_x.npy", mmap_mode="r"), np.load(prefix + "_y.npy", mmap_mode="r"))
    Xt, Yt = sets["train"]
    Xv, Yv = sets["val"]
    t_data = time.time() - t_start

    net = WorldNet()
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=a.lr, total_steps=a.steps, pct_start=0.05)
    best, best_step, history = -1.0, -1, []
    t0 = time.time()
    ema = None
    for step in range(1, a.steps + 1):
        idx = rng.integers(0, len(Xt), a.batch)
        c = a.crop if 0 < a.crop < NX else NX
        xs, ys = [], []
        for i in idx:
            ox, oy = rng.integers(0, NX - c + 1), rng.integers(0, NY - c + 1)
            xs.append(np.asarray(Xt[i, :, ox:ox + c, oy:oy + c], np.float32))
            ys.append(np.asarray(Yt[i, :, :, ox:ox + c, oy:oy + c], np.float32))
        x, y = torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys))
        if rng.random() < 0.5:
            x, y = flip_y(x, y)
        loss, parts = loss_fn(net(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        capped = a.max_minutes > 0 and time.time() - t0 > 60.0 * a.max_minutes
        ema = loss.item() if ema is None else 0.98 * ema + 0.02 * loss.item()
        if step % 10 == 0 or step == a.steps:
            progress(step, a.steps, t0, f"loss {ema:.4f} (bce {parts[0]:.3f} height {parts[1]:.3f} flow {parts[2]:.3f})")
        if step % a.val_every == 0 or step == a.steps or capped:
            iou = validate(net, Xv, Yv)
            history.append({"step": step, "loss": ema, "val_movable_iou": iou, "s": time.time() - t0})
            sys.stderr.write(f"\nstep {step}: validation movable IoU {100 * iou:.2f} %\n")
            if iou > best:
                best, best_step = iou, step
                export(net, a.out)
        if capped:
            sys.stderr.write(f"time cap of {a.max_minutes} min reached after step {step}\n")
            break
    steps_done = step
    summary = {"train_seed": a.train_seed, "train_count": a.train_count, "val_seed": a.val_seed,
               "val_count": a.val_count, "steps": a.steps, "steps_done": steps_done, "batch": a.batch, "crop": a.crop, "lr": a.lr,
               "seed": a.seed, "threads": a.threads, "best_step": best_step, "best_val_movable_iou": best,
               "data_s": t_data, "train_s": time.time() - t0, "history": history,
               "parameters": sum(p.numel() for p in net.parameters())}
    print(json.dumps(summary, indent=1))
    if a.log:
        json.dump(summary, open(a.log, "w"), indent=1)


if __name__ == "__main__":
    main()
