"""The learned planner's Python side against its C++ side (run by ctest, tests/learned_planner/
CMakeLists.txt, which sets the tool paths and OCC4D_LEARNED_PLANNER_DIR).

PlannerParity: candidate rows of three simulated sequences (seed 9201, never used for training or
selection) from occ4d-plan-data; the committed weights scored by PyTorch (planner.pt) and by
OpenCV dnn (planner.onnx, compiled into occ4d_planner) must agree, and so must the candidate each
picks.
PlannerTrainingSmoke: train.py for one epoch on six sequences; its ONNX export loads in OpenCV and
occ4d-plan-eval plans with it (--learned-planner-model); a missing file is refused with exit 2."""

import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

DIR = os.environ.get("OCC4D_LEARNED_PLANNER_DIR", "")
PLAN_DATA = os.environ.get("OCC4D_PLAN_DATA", "")
PLAN_EVAL = os.environ.get("OCC4D_PLAN_EVAL", "")
DUMP = os.environ.get("OCC4D_LEARNED_PLANNER_DUMP", "")


def need_env():
    missing = [n for n, v in (("OCC4D_LEARNED_PLANNER_DIR", DIR), ("OCC4D_PLAN_DATA", PLAN_DATA),
                              ("OCC4D_PLAN_EVAL", PLAN_EVAL), ("OCC4D_LEARNED_PLANNER_DUMP", DUMP)) if not v]
    if missing:
        raise RuntimeError("run through ctest (tests/learned_planner/CMakeLists.txt): " + ", ".join(missing) +
                           " not set")
    sys.path.insert(0, DIR)


class LearnedPlannerPython(unittest.TestCase):
    def test_PlannerParity(self):
        need_env()
        import torch
        from occ4d_planner_net import FEATURES, ScorerNet
        with tempfile.TemporaryDirectory() as tmp:
            data = os.path.join(tmp, "d.npz")
            subprocess.run([PLAN_DATA, "-n", "3", "--seed", "9201", "-f", "kinematic", "-f", "oracle", "-q",
                            "-o", data], check=True)
            feats = np.load(data)["features"].astype(np.float32)
            rows = feats.reshape(-1, FEATURES)
            np.save(os.path.join(tmp, "f.npy"), rows)
            subprocess.run([DUMP, os.path.join(tmp, "f.npy"), os.path.join(tmp, "s.npy")], check=True)
            cpp = np.load(os.path.join(tmp, "s.npy"))
        state = torch.load(os.path.join(DIR, "planner.pt"))
        net = ScorerNet(state["body.0.weight"].shape[0])
        net.load_state_dict(state)
        net.eval()
        with torch.no_grad():
            py = net(torch.from_numpy(rows)).numpy().reshape(-1)
        diff = np.abs(py - cpp)
        print(f"{len(rows)} candidate rows: max |torch - OpenCV| {diff.max():.2e}, score spread "
              f"{py.min():.2f}..{py.max():.2f}")
        self.assertEqual(cpp.shape, py.shape)
        self.assertLess(diff.max(), 1e-3 * max(1.0, np.abs(py).max()))
        per = feats.shape[1]
        self.assertTrue(np.array_equal(py.reshape(-1, per).argmax(1), cpp.reshape(-1, per).argmax(1)))

    def test_PlannerTrainingSmoke(self):
        need_env()
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "planner.onnx")
            subprocess.run([sys.executable, os.path.join(DIR, "train.py"), "--plan-data", PLAN_DATA, "--work", tmp,
                            "--train-count", "6", "--chunk", "6", "--val-count", "3", "--epochs", "1",
                            "--batch", "2", "--threads", "1", "--out", out], check=True)
            self.assertTrue(os.path.getsize(out) > 1000)
            self.assertTrue(os.path.isfile(os.path.join(tmp, "planner.pt")))
            self.assertTrue(os.path.isfile(os.path.join(tmp, "training_summary.json")))
            r = subprocess.run([PLAN_EVAL, "-n", "4", "--seed", "9202", "-f", "kinematic", "--planner", "learned",
                                "--learned-planner-model", out], capture_output=True, text=True)
            self.assertIn(r.returncode, (0, 1), r.stderr)  # 1: did not beat the baseline on 4 sequences
            self.assertIn("scorer: learned", r.stdout)
            bad = subprocess.run([PLAN_EVAL, "-n", "1", "--planner", "learned", "--learned-planner-model",
                                  os.path.join(tmp, "missing.onnx")], capture_output=True, text=True)
            self.assertEqual(bad.returncode, 2)
            self.assertIn("missing.onnx", bad.stderr)
            junk = os.path.join(tmp, "junk.onnx")
            with open(junk, "w") as f:
                f.write("not a model")
            bad = subprocess.run([PLAN_EVAL, "-n", "1", "--planner", "learned", "--learned-planner-model", junk],
                                 capture_output=True, text=True)
            self.assertEqual(bad.returncode, 2)
            self.assertIn("ONNX", bad.stderr)


if __name__ == "__main__":
    unittest.main()
