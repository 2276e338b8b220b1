# Fixtures for the occ4d Python module tests: a real occ4d-server process on its own DDS domain.
# ctest passes OCC4D_SERVER_EXE, OCC4D_TEST_DOMAIN and PYTHONPATH (the built module). Domains:
# OCC4D_TEST_DOMAIN (192) for the modules on the `server` fixture; test_cancel.py 156,
# test_render_export.py 157, test_parity.py 160 (tests/integration/test_domains.hpp lists them).
import contextlib
import os
import re
import subprocess
import tempfile
import time

import numpy as np
import pytest

import occ4d

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))


@contextlib.contextmanager
def running_server(domain, *settings):
    """An occ4d-server process on `domain` with an export_dir of its own and `settings` ("key=value"
    for --set); yields dict(domain, export_dir, log). Stopped (SIGTERM, then SIGKILL) on exit."""
    exe = os.environ.get("OCC4D_SERVER_EXE")
    assert exe and os.path.exists(exe), "OCC4D_SERVER_EXE must name the occ4d-server binary (ctest sets it)"
    root = tempfile.mkdtemp(prefix="occ4d_pytest_")
    export_dir = os.path.join(root, "exports")
    os.mkdir(export_dir)
    args = [exe, "--domain", str(domain), "--log-level", "warn", "--set", "export_dir=" + export_dir]
    for setting in ("map.resolution=0.5",) + settings:
        args += ["--set", setting]
    # The log goes to a file (a pipe nobody reads would stall a talkative server).
    log = open(os.path.join(root, "server.log"), "wb")
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    try:
        yield {"domain": domain, "export_dir": export_dir, "log": log.name}
    finally:
        log.close()
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def server():
    """This module's server on OCC4D_TEST_DOMAIN (modules that need another configuration start
    their own with running_server, on a domain of their own)."""
    with running_server(int(os.environ.get("OCC4D_TEST_DOMAIN", "192"))) as s:
        yield s


GRID = {"origin": [-10.0, -10.0, -2.0], "voxel_size": [0.5, 0.5, 0.5], "dims": [40, 40, 8]}


def car_step(x_cell, label=4):
    """A 4 x 2 x 2 block of `label` at cells x_cell.., y 19..20, z 4..5, with backward flow -1 m in x."""
    cells = np.array([[x, y, z] for x in range(x_cell, x_cell + 4) for y in (19, 20) for z in (4, 5)], np.int32)
    sem = np.hstack([cells, np.full((len(cells), 1), label, np.int32)])
    flow = np.hstack([cells.astype(np.float32), np.tile(np.float32([-1.0, 0.0, 0.0]), (len(cells), 1))])
    return {"semantics": sem, "probability": np.full(len(cells), 0.9, np.float32), "flow": flow}


def wait_until(what, done, timeout=60.0):
    """Polls done() until it is true; fails naming `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, "%s: not within %.0f s" % (what, timeout)
        time.sleep(0.005)


def wait_fused(client, n, timeout=30.0):
    wait_until("server fuses %d frames" % n, lambda: client.status()["frames_fused"] >= n, timeout)


# ---- The C++ client's API read from its headers, and the module's from its signatures (the
# surface tests in test_api.py and test_parity.py).

CLIENT_HEADERS = os.path.join(ROOT, "client", "include", "occ4d", "client")
STRUCT_HEADERS = [os.path.join(CLIENT_HEADERS, "types.hpp"), os.path.join(CLIENT_HEADERS, "export.hpp"),
                  os.path.join(ROOT, "model", "core", "include", "occ4d", "model", "frame.hpp")]


def cpp_struct_members(name):
    """(type, name) of the data members of `struct name` in the client's headers (or the model's
    frame.hpp): one member per line, at the struct's indentation (method bodies are deeper)."""
    for path in STRUCT_HEADERS:
        m = re.search(r"\nstruct %s \{\n(.*?)\n\};" % name, open(path).read(), re.S)
        if m:
            break
    else:
        raise AssertionError("no struct %s in %s" % (name, STRUCT_HEADERS))
    members = []
    for line in m.group(1).split("\n"):
        line = line.split("//")[0].rstrip()
        f = re.match(r"^  (\w[\w:<>, ]*?)\s+(\w+)(\s*=\s*.+|\{[^}]*\})?;$", line)
        if f:
            members.append((f.group(1), f.group(2)))
    return members


def cpp_struct_fields(name):
    return [n for _, n in cpp_struct_members(name)]


def signature_of(member, method=True):
    """Parameter names and default texts from the pybind11 signature line (of a method: without self)."""
    first = member.__doc__.split("\n")[0]
    inner = first[first.index("(") + 1:first.rindex(") ->")]
    params, depth, cur = [], 0, ""
    for ch in inner:
        depth += ch in "([{"
        depth -= ch in ")]}"
        if ch == "," and depth == 0:
            params.append(cur.strip())
            cur = ""
        else:
            cur += ch
    params.append(cur.strip())
    out = []
    for p in params[1 if method else 0:]:
        if not p:  # no parameters
            continue
        name = p.split(":")[0].strip()
        default = p.split("=", 1)[1].strip() if "=" in p else None
        out.append((name, default))
    return out
