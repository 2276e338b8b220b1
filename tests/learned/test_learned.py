"""The learned forecaster's Python side against its C++ side (run by ctest, tests/learned/
CMakeLists.txt, which sets OCC4D_SIM, OCC4D_LEARNED_DUMP and OCC4D_LEARNED_DIR).

Parity: one simulated sequence (seed 9001, never used for training) is encoded by the Python
encoder and by the C++ encoder (occ4d-learned-dump); the committed weights run in PyTorch
(learned.pt) and in OpenCV dnn (learned.onnx, compiled in). The largest differences are printed.
TrainingSmoke: train.py for a few steps on two sequences and one of slow traffic; its ONNX export
runs in OpenCV, and occ4d-forecast-eval scores it with --learned-model (a missing file: exit 2).
ServerModelFile: occ4d-server with `forecaster: learned` and a missing, malformed or valid
`learned_model` file: a clear startup error naming the file, or a config that validates."""

import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

LEARNED_DIR = os.environ.get("OCC4D_LEARNED_DIR", "")
SIM = os.environ.get("OCC4D_SIM", "")
DUMP = os.environ.get("OCC4D_LEARNED_DUMP", "")
SERVER = os.environ.get("OCC4D_SERVER", "")
FORECAST_EVAL = os.environ.get("OCC4D_FORECAST_EVAL", "")


def need_env():
    missing = [n for n, v in (("OCC4D_LEARNED_DIR", LEARNED_DIR), ("OCC4D_SIM", SIM), ("OCC4D_LEARNED_DUMP", DUMP))
               if not v]
    if missing:
        raise RuntimeError("run through ctest (tests/learned/CMakeLists.txt): " + ", ".join(missing) + " not set")
    sys.path.insert(0, LEARNED_DIR)


class LearnedPython(unittest.TestCase):
    def test_Parity(self):
        need_env()
        import torch
        from occ4d_learned_data import load_sequence
        from occ4d_learned_net import WorldNet
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run([SIM, "-o", os.path.join(tmp, "set"), "-n", "1", "--seed", "9001", "-q"], check=True)
            seq = os.path.join(tmp, "set", "seq_00000")
            subprocess.run([DUMP, seq, os.path.join(tmp, "cpp")], check=True)
            x_py, _ = load_sequence(seq)
            x_cpp = np.load(os.path.join(tmp, "cpp", "input.npy"))
            y_cpp = np.load(os.path.join(tmp, "cpp", "output.npy"))
        self.assertEqual(x_py.shape, x_cpp.shape)
        dx = np.abs(x_py - x_cpp)
        print(f"\ninput: largest |python - c++| = {dx.max():.3g} over {dx.size} values "
              f"({int((dx > 1e-6).sum())} differ by more than 1e-6)")
        self.assertLess(dx.max(), 1e-5)
        net = WorldNet()
        net.load_state_dict(torch.load(os.path.join(LEARNED_DIR, "learned.pt")))
        net.eval()
        with torch.no_grad():
            y_py = net(torch.from_numpy(x_py)[None])[0].numpy()
        self.assertEqual(y_py.shape, y_cpp.shape)
        dy = np.abs(y_py - y_cpp)
        print(f"output: largest |pytorch - opencv dnn| = {dy.max():.3g} (outputs span "
              f"{y_py.min():.3g} .. {y_py.max():.3g}); movable decisions that differ: "
              f"{int(((y_py[0::5] > 0) != (y_cpp[0::5] > 0)).sum())} of {y_py[0::5].size}")
        self.assertLess(dy.max(), 1e-3)

    def test_TrainingSmoke(self):
        need_env()
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "smoke.onnx")
            log = os.path.join(tmp, "summary.json")
            subprocess.run([sys.executable, os.path.join(LEARNED_DIR, "train.py"), "--sim", SIM, "--work", tmp,
                            "--train-count", "2", "--val-count", "1", "--steps", "4", "--batch", "2", "--crop", "32",
                            "--val-every", "2", "--threads", "1", "--jobs", "1", "--slow-count", "1",
                            "--out", out, "--log", log],
                           check=True)
            summary = json.load(open(log))
            self.assertEqual(summary["steps_done"], 4)
            self.assertEqual(summary["slow_count"], 1)
            self.assertTrue(os.path.isdir(os.path.join(tmp, "slow0.15_seed103_n1", "seq_00000")))
            self.assertTrue(all(np.isfinite(h["loss"]) for h in summary["history"]))
            self.assertTrue(os.path.isfile(out) and os.path.isfile(os.path.splitext(out)[0] + ".pt"))
            seq = os.path.join(tmp, "val_seed102_n1", "seq_00000")
            # The fresh export loads and runs in OpenCV dnn through the C++ forecaster.
            subprocess.run([DUMP, seq, os.path.join(tmp, "cpp"), out], check=True)
            y = np.load(os.path.join(tmp, "cpp", "output.npy"))
            self.assertTrue(np.isfinite(y).all())
            if not FORECAST_EVAL:
                raise RuntimeError("OCC4D_FORECAST_EVAL not set: run through ctest")
            # The eval tool runs the fresh model in place of the built-in one.
            val = os.path.join(tmp, "val_seed102_n1")
            r = subprocess.run([FORECAST_EVAL, "--gt", val, "--score", "-m", "learned-net", "--learned-model", out],
                               capture_output=True, text=True, timeout=600)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn("learned-net", r.stdout)
            r = subprocess.run([FORECAST_EVAL, "--gt", val, "--score", "-m", "learned",
                                "--learned-model", os.path.join(tmp, "missing.onnx")],
                               capture_output=True, text=True, timeout=600)
            self.assertEqual(r.returncode, 2)
            self.assertIn("--learned-model", r.stderr)
            self.assertIn("cannot be read", r.stderr)

    def test_ServerModelFile(self):
        need_env()
        if not SERVER:
            raise RuntimeError("OCC4D_SERVER not set: run through ctest")
        with tempfile.TemporaryDirectory() as tmp:
            bad = os.path.join(tmp, "bad.onnx")
            with open(bad, "wb") as f:
                f.write(b"\x08\x07not a model at all")
            cases = ((os.path.join(tmp, "missing.onnx"), 2, "cannot be read"),
                     (bad, 2, "not a usable ONNX model"),
                     (os.path.join(LEARNED_DIR, "learned.onnx"), 0, ""))
            for path, rc, message in cases:
                r = subprocess.run([SERVER, "--set", "forecaster=learned", "--set", "learned_model=" + path,
                                    "--print-config"], capture_output=True, text=True, timeout=300)
                print(f"\n{os.path.basename(path)}: rc {r.returncode}: {r.stderr.strip()[:300]}")
                self.assertEqual(r.returncode, rc, r.stderr)
                if message:
                    self.assertIn("learned_model '" + path + "'", r.stderr)
                    self.assertIn(message, r.stderr)
                else:
                    self.assertIn("learned_model: " + path, r.stdout)


if __name__ == "__main__":
    unittest.main()
