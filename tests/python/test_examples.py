# The README's Python examples run as programs against a real occ4d-server: the world-model loop
# publishes forecasts, the planner queries them and picks a trajectory that avoids the cars.
import os
import subprocess
import sys
import time

import occ4d


def run(script, *args):
    path = os.path.join(os.environ["OCC4D_EXAMPLES_DIR"], script)
    env = dict(os.environ)
    return subprocess.run([sys.executable, path, *args], capture_output=True, text=True, timeout=300, env=env)


def test_world_model_loop_then_planner(server):
    # This module's own server (conftest's fixture is per module): only the examples' frames.
    domain = str(server["domain"])
    wm = run("world_model_loop.py", "--domain", domain, "--frames", "4", "--steps", "5")
    assert wm.returncode == 0, wm.stdout + wm.stderr
    assert wm.stdout.count("published forecast") == 4
    c = occ4d.Client(domain=server["domain"], timeout=20.0)
    deadline = time.monotonic() + 30
    while c.status()["newest_stamp"] < 1.5:  # the last of the 4 forecasts is fused
        assert time.monotonic() < deadline, c.status()
        time.sleep(0.05)
    plan = run("planner.py", "--domain", domain)
    assert plan.returncode == 0, plan.stdout + plan.stderr
    assert "python planner:" in plan.stdout and "server planner:" in plan.stdout
    assert "in the lane ahead now:" in plan.stdout
