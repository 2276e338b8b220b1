# Fixtures for the occ4d Python module tests: a real occ4d-server process on its own DDS domain.
# ctest passes OCC4D_SERVER_EXE, OCC4D_TEST_DOMAIN and PYTHONPATH (the built module).
import os
import subprocess
import tempfile
import time

import numpy as np
import pytest

import occ4d


@pytest.fixture(scope="module")
def server():
    exe = os.environ.get("OCC4D_SERVER_EXE")
    assert exe and os.path.exists(exe), "OCC4D_SERVER_EXE must name the occ4d-server binary (ctest sets it)"
    domain = int(os.environ.get("OCC4D_TEST_DOMAIN", "192"))
    export_dir = tempfile.mkdtemp(prefix="occ4d_pytest_export_")
    proc = subprocess.Popen([exe, "--domain", str(domain), "--log-level", "warn", "--set", "export_dir=" + export_dir, "--set", "map.resolution=0.5"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        yield {"domain": domain, "export_dir": export_dir}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


GRID = {"origin": [-10.0, -10.0, -2.0], "voxel_size": [0.5, 0.5, 0.5], "dims": [40, 40, 8]}


def car_step(x_cell, label=4):
    """A 4 x 2 x 2 block of `label` at cells x_cell.., y 19..20, z 4..5, with backward flow -1 m in x."""
    cells = np.array([[x, y, z] for x in range(x_cell, x_cell + 4) for y in (19, 20) for z in (4, 5)], np.int32)
    sem = np.hstack([cells, np.full((len(cells), 1), label, np.int32)])
    flow = np.hstack([cells.astype(np.float32), np.tile(np.float32([-1.0, 0.0, 0.0]), (len(cells), 1))])
    return {"semantics": sem, "probability": np.full(len(cells), 0.9, np.float32), "flow": flow}


def wait_fused(client, n, timeout=30.0):
    deadline = time.monotonic() + timeout
    while client.status()["frames_fused"] < n:
        assert time.monotonic() < deadline, "server did not fuse %d frames in %.0f s" % (n, timeout)
        time.sleep(0.05)
