# Run by run_pip_venv.sh with the venv's interpreter: occ4d as pip installed it (module, stubs,
# metadata), then publish / query / plan against a real occ4d-server.
import importlib.metadata
import os
import subprocess
import sys
import time

import numpy as np

import occ4d

server_exe, domain, venv = sys.argv[1], int(sys.argv[2]), os.path.realpath(sys.argv[3])
assert os.path.realpath(occ4d.__file__).startswith(venv + os.sep), occ4d.__file__
assert importlib.metadata.version("occ4d") == occ4d.__version__, (importlib.metadata.version("occ4d"), occ4d.__version__)
assert os.path.exists(os.path.join(os.path.dirname(occ4d.__file__), "occ4d.pyi")), "stubs not installed"

server = subprocess.Popen([server_exe, "--domain", str(domain), "--log-level", "warn", "--set", "map.resolution=0.5"])
try:
    grid = {"origin": [-10.0, -10.0, -2.0], "voxel_size": [0.5, 0.5, 0.5], "dims": [40, 40, 8]}
    cells = np.array([[x, y, z] for x in range(24, 28) for y in (19, 20) for z in (4, 5)])
    steps = [{"semantics": np.hstack([cells + [4 * j, 0, 0], np.full((len(cells), 1), 4)])} for j in range(4)]
    pub = occ4d.FramePublisher(domain=domain, timeout=60.0, source_id="pip")
    assert pub.publish_forecast(stamp=10.0, T_world_ego=np.eye(4), grid=grid, steps=steps) == 0
    c = occ4d.Client(domain=domain, timeout=30.0)
    deadline = time.monotonic() + 60
    while c.status()["frames_fused"] < 1:
        assert time.monotonic() < deadline, "the forecast was not fused"
        time.sleep(0.05)
    a = c.occupancy(np.array([[2.25, 0.25, 0.25], [-8.0, -8.0, 0.0]]), t=0.0)
    assert list(a["state"]) == [occ4d.OCCUPIED, occ4d.FREE], a
    p = c.plan(command="forward", horizon=3, speed=3.0)
    assert p["best"]["waypoints"].shape == (3, 7), p["best"]["waypoints"].shape
    print("pip round trip: occ4d %s from %s, %d candidates evaluated" % (occ4d.__version__, occ4d.__file__,
                                                                          p["candidates_evaluated"]))
finally:
    server.terminate()
    server.wait(timeout=30)
