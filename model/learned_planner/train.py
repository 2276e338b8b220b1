#!/usr/bin/python3
"""Trains the learned planner's scorer by imitation of the simulator's expert and exports it to ONNX.

One command (seeded; reproducible up to floating-point summation order on one machine):

  nice -n 10 /usr/bin/python3 model/learned_planner/train.py --plan-data build/tools/plan_eval/occ4d-plan-data

generates the training set (simulated seed --train-seed) and the selection set (--val-seed) with
occ4d-plan-data into --work (layers from the kinematic and learned forecasters and the oracle:
the planner must choose well on each), trains for --epochs with a progress bar, keeps the epoch
with the best selection score and writes --out (ONNX) and the same weights as a PyTorch state
dict (.pt) and training_summary.json next to it. Real sequences are never used; the held-out
evaluation seeds (MODEL_CARD.md) are not touched here.

The loss, per sample (one sequence and one layer source, the command's 600 candidates):
  * imitation: cross-entropy of the softmax over the candidates the planner may choose (those
    that pass its hard safety test on the forecast, when any does) toward a soft target
    exp(-L2 / tau) on the candidates that do not collide with the ground truth, L2 the mean over
    1, 2 and 3 s of the distance to the expert's waypoints (the metric's L2);
  * collision margin (Drive-OccWorld / ST-P3's collision-aware max-margin): every candidate that
    collides with ground-truth movables must score at least --margin below the target's best.
"""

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
from occ4d_planner_net import FEATURES, ScorerNet, export_onnx  # noqa: E402

METRIC_STEPS = [1, 3, 5]  # waypoints at 1, 2 and 3 s (0-based indices of the 0.5 s steps)


def progress(i, n, start, extra=""):
    width = 30
    done = int(width * i / max(n, 1))
    el = time.time() - start
    eta = el / max(i, 1) * (n - i)
    sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {el:5.0f} s, eta {eta:4.0f} s {extra}")
    sys.stderr.flush()
    if i == n:
        sys.stderr.write("\n")


def generate(tool, out, seed, count, first, sources, sensors):
    if os.path.isfile(out):
        print(f"reusing {out}", file=sys.stderr)
        return
    cmd = [tool, "-n", str(count), "--first", str(first), "--seed", str(seed), "-o", out]
    for s in sources:
        cmd += ["-f", s]
    for s in sensors:
        cmd += ["--sensor", s]
    subprocess.run(cmd, check=True)


def load(paths):
    parts = [np.load(p) for p in paths]
    cat = lambda k: np.concatenate([p[k] for p in parts])  # noqa: E731
    feats = cat("features").astype(np.float32)
    l2 = cat("l2")[:, :, METRIC_STEPS].mean(-1).astype(np.float32)
    gt_col = cat("gt_collision").any(-1)
    fc_col = cat("forecast_colliding") > 0
    cv_l2 = cat("cv_l2")[:, METRIC_STEPS].mean(-1)
    cv_col = cat("cv_collision")[:, METRIC_STEPS]
    gt_col_steps = cat("gt_collision")[:, :, METRIC_STEPS]
    return dict(features=feats, l2=l2, gt_col=gt_col, fc_col=fc_col, cv_l2=cv_l2, cv_col=cv_col,
                gt_col_steps=gt_col_steps, source=cat("source"))


def choose(scores, fc_col):
    """The planner's choice (planner.cpp planLearned): the best score among the candidates without a
    forecast collision, if any; otherwise among all."""
    s = np.where(fc_col, -np.inf, scores)
    none_safe = ~(~fc_col).any(1)
    s[none_safe] = scores[none_safe]
    return s.argmax(1)


def evaluate(net, data, batch=64):
    net.eval()
    out = []
    with torch.no_grad():
        for b in range(0, len(data["features"]), batch):
            x = torch.from_numpy(data["features"][b:b + batch])
            out.append(net(x.reshape(-1, FEATURES)).reshape(x.shape[0], x.shape[1]).numpy())
    scores = np.concatenate(out)
    pick = choose(scores, data["fc_col"])
    idx = np.arange(len(pick))
    res = {}
    for s in sorted(set(data["source"].tolist())):
        m = data["source"] == s
        l2 = data["l2"][idx, pick][m].mean()
        col = data["gt_col_steps"][idx, pick][m].mean() * 100
        res[int(s)] = dict(l2=float(l2), cv_l2=float(data["cv_l2"][m].mean()),
                           collision=float(col), cv_collision=float(data["cv_col"][m].mean() * 100))
    return res


def selection_score(res):
    # Lower is better: L2 relative to constant velocity plus collisions relative to it, every source.
    return sum(r["l2"] / r["cv_l2"] + r["collision"] / max(r["cv_collision"], 0.1) for r in res.values())


def loss_of(net, x, l2, gt_col, fc_col, tau, margin, margin_weight):
    B, C, _ = x.shape
    s = net(x.reshape(-1, FEATURES)).reshape(B, C)
    allowed = ~fc_col
    allowed = torch.where(allowed.any(1, keepdim=True), allowed, torch.ones_like(allowed))
    good = allowed & ~gt_col
    has_good = good.any(1)
    # Soft target toward the candidates nearest the expert, among the safe ones.
    rel = l2 - torch.where(good, l2, torch.full_like(l2, 1e9)).min(1, keepdim=True).values
    target = torch.where(good, torch.exp(-rel / tau), torch.zeros_like(l2))
    target = target / target.sum(1, keepdim=True).clamp_min(1e-12)
    logp = F.log_softmax(s.masked_fill(~allowed, -1e9), 1)
    ce = -(target * logp.clamp_min(-1e4)).sum(1)
    ce = ce[has_good].mean() if has_good.any() else s.sum() * 0
    # Margin: ground-truth colliders score below the best target candidate.
    best = torch.where(good, s, torch.full_like(s, -1e9)).max(1, keepdim=True).values
    hinge = F.relu(margin + s - best) * (gt_col & allowed & has_good[:, None]).float()
    mg = hinge.sum(1) / (gt_col & allowed).float().sum(1).clamp_min(1)
    return ce + margin_weight * mg[has_good].mean() if has_good.any() else ce


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plan-data", default="build/tools/plan_eval/occ4d-plan-data", help="occ4d-plan-data binary")
    ap.add_argument("--work", default="/tmp/occ4d-planner-train", help="where the generated sets go")
    ap.add_argument("--train-seed", type=int, default=201)
    ap.add_argument("--train-count", type=int, default=4000, help="simulated training sequences")
    ap.add_argument("--val-seed", type=int, default=202)
    ap.add_argument("--val-count", type=int, default=500, help="simulated selection sequences")
    ap.add_argument("--sources", default="kinematic,oracle,learned", help="layer sources of the samples")
    ap.add_argument("--sensors", default="voxel,nuscenes32,pandar64",
                    help="the simulator's ground sampling per sequence, in turn (occ4d-plan-data --sensor)")
    ap.add_argument("--chunk", type=int, default=1000, help="sequences per generated file")
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--batch", type=int, default=32, help="samples (x 600 candidates) per step")
    ap.add_argument("--sub", type=int, default=128,
                    help="candidates per sample in a training step: the 16 nearest the expert and random others "
                         "(0 = all 600)")
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--hidden", type=int, default=32)
    ap.add_argument("--tau", type=float, default=0.3, help="m: softness of the imitation target")
    ap.add_argument("--margin", type=float, default=2.0)
    ap.add_argument("--margin-weight", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0, help="torch seed (initialisation, batch order)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default=os.path.join(here, "planner.onnx"))
    a = ap.parse_args()

    torch.manual_seed(a.seed)
    np.random.seed(a.seed)
    torch.set_num_threads(a.threads)
    os.makedirs(a.work, exist_ok=True)
    sources = a.sources.split(",")
    sensors = a.sensors.split(",")
    tag = "-".join(sources) + "_" + "-".join(sensors)  # a set made with other settings is not reused
    t0 = time.time()
    train_files = []
    for first in range(0, a.train_count, a.chunk):
        count = min(a.chunk, a.train_count - first)
        p = os.path.join(a.work, f"train_{a.train_seed}_{first}_{count}_{tag}.npz")
        generate(a.plan_data, p, a.train_seed, count, first, sources, sensors)
        train_files.append(p)
    val_file = os.path.join(a.work, f"val_{a.val_seed}_0_{a.val_count}_{tag}.npz")
    generate(a.plan_data, val_file, a.val_seed, a.val_count, 0, sources, sensors)
    train, val = load(train_files), load([val_file])
    data_s = time.time() - t0
    print(f"data: {len(train['features'])} training samples, {len(val['features'])} selection samples "
          f"({data_s:.0f} s)", file=sys.stderr)

    feats = train["features"].reshape(-1, FEATURES)
    mean, std = feats.mean(0), feats.std(0)
    std = np.where(std < 1e-3, 1.0, std)  # constant features (the spare slot) pass through
    net = ScorerNet(a.hidden, mean, std)
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    n = len(train["features"])
    steps_per_epoch = n // a.batch
    total = steps_per_epoch * a.epochs
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, total)
    X = torch.from_numpy(train["features"])
    L2 = torch.from_numpy(train["l2"])
    GT = torch.from_numpy(train["gt_col"])
    FC = torch.from_numpy(train["fc_col"])
    best, best_state, best_epoch, history = None, None, -1, []
    start, step = time.time(), 0
    for epoch in range(a.epochs):
        net.train()
        perm = torch.randperm(n)
        run = 0.0
        for b in range(steps_per_epoch):
            idx = perm[b * a.batch:(b + 1) * a.batch]
            x, l2, gt, fc = X[idx], L2[idx], GT[idx], FC[idx]
            if 0 < a.sub < x.shape[1]:
                # The softmax over a subset: always the candidates nearest the expert, then random ones.
                key = torch.rand(l2.shape)
                key.scatter_(1, l2.topk(16, largest=False).indices, -1.0)
                sel = key.topk(a.sub, largest=False).indices
                x = x.gather(1, sel[..., None].expand(-1, -1, x.shape[2]))
                l2, gt, fc = l2.gather(1, sel), gt.gather(1, sel), fc.gather(1, sel)
            loss = loss_of(net, x, l2, gt, fc, a.tau, a.margin, a.margin_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            run += float(loss)
            step += 1
            if step % 20 == 0 or step == total:
                progress(step, total, start, f"epoch {epoch + 1} loss {run / (b + 1):.3f}")
        res = evaluate(net, val)
        score = selection_score(res)
        history.append(dict(epoch=epoch + 1, loss=run / steps_per_epoch, selection=score, sets=res))
        names = {i: s for i, s in enumerate(sources)}
        line = "; ".join(f"{names[k]} L2 {r['l2']:.2f} (cv {r['cv_l2']:.2f}) col {r['collision']:.2f} % "
                         f"(cv {r['cv_collision']:.2f})" for k, r in res.items())
        print(f"\nepoch {epoch + 1}: selection {score:.3f}: {line}", file=sys.stderr)
        if best is None or score < best:
            best, best_epoch = score, epoch + 1
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
    net.load_state_dict(best_state)
    export_onnx(net, a.out)
    torch.save(best_state, os.path.splitext(a.out)[0] + ".pt")
    summary = dict(vars(a), sources=sources, data_s=data_s, train_s=time.time() - start, best_epoch=best_epoch,
                   best_selection=best, history=history, train_samples=n, val_samples=len(val["features"]))
    summary.pop("plan_data")
    summary.pop("work")
    summary.pop("out")
    with open(os.path.join(os.path.dirname(a.out), "training_summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(f"best epoch {best_epoch} (selection {best:.3f}) -> {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
