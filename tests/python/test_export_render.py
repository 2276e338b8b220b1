# Client.export (written and streamed) and Client.render / render_image (issue 28 "Python on par":
# the C++ ExportClient's calls) against a real occ4d-server, and the streamed files named as
# `occ4d export --stream --out DIR` names them. Domain 157.
import os
import subprocess
import tempfile

import numpy as np
import pytest

import occ4d
from conftest import GRID, car_step, running_server, wait_fused

DOMAIN = 157
EGO_X = 100.0  # the ego's world position: world and ego frame points differ by this in x


@pytest.fixture(scope="module")
def fed():
    """The server after one forecast of 4 layers (t = 10.0 .. 11.5 s): a car at x = 2..4 m ahead
    of an ego at world x = 100 m."""
    with running_server(DOMAIN) as s:
        pub = occ4d.FramePublisher(domain=DOMAIN, timeout=30.0, source_id="export")
        pose = np.eye(4)
        pose[0, 3] = EGO_X
        pub.publish_forecast(stamp=10.0, T_world_ego=pose, grid=GRID, steps=[car_step(24 + 4 * j) for j in range(4)])
        client = occ4d.Client(domain=DOMAIN, timeout=30.0)
        wait_fused(client, 1)
        yield dict(s, client=client, keys=[l["key"] for l in client.status()["layers"]])


def png_size(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n", data[:8]
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def ascii_points(pcd):
    """The x, y, z of an ASCII PCD's points."""
    text = pcd.decode()
    assert "FIELDS x y z label probability flow_x flow_y flow_z t" in text
    rows = text.split("DATA ascii\n", 1)[1].split("\n")
    return np.array([[float(v) for v in r.split()[:3]] for r in rows if r.strip()])


def test_render_returns_png_and_gif_bytes(fed):
    c, keys = fed["client"], fed["keys"]
    bev = c.render_image(layers=[keys[2]], mode="bev", range_m=20.0, px_per_m=4.0)
    assert bev["mime"] == "image/png" and png_size(bev["bytes"]) == (160, 160)
    strip = c.render(layers=[0, 1, 2], relative=True, mode="strip", range_m=20.0, px_per_m=4.0)
    assert isinstance(strip, bytes) and png_size(strip) == (3 * 160 + 2 * 4, 160)  # 4 px separators
    gif = c.render_image(mode="gif", range_m=20.0, px_per_m=4.0)
    assert gif["mime"] == "image/gif" and gif["bytes"][:6] == b"GIF89a"
    assert int.from_bytes(gif["bytes"][6:8], "little") == 160  # logical screen width
    # Defaults: the server's view (51.2 m at 5 px/m) of the current layer.
    assert png_size(c.render()) == (512, 512)


def test_render_writes_to_a_path_named_for_its_mode(fed):
    c = fed["client"]
    d = tempfile.mkdtemp(prefix="occ4d_render_")
    png = os.path.join(d, "new", "bev.png")
    data = c.render(range_m=10.0, px_per_m=2.0, out=png)
    assert open(png, "rb").read() == data and png_size(data) == (40, 40)
    gif = os.path.join(d, "anim.gif")  # mode from the name, as `occ4d render --out x.gif`
    image = c.render_image(range_m=10.0, px_per_m=2.0, out=gif)
    assert image["mime"] == "image/gif" and open(gif, "rb").read() == image["bytes"]
    with pytest.raises(ValueError, match=r"render mode 'gif' makes a GIF; name the output .gif \(got '.*x.png'\)"):
        c.render(mode="gif", out=os.path.join(d, "x.png"))
    with pytest.raises(ValueError, match="render mode 'strip' makes a PNG; name the output .png"):
        c.render(mode="strip", out=os.path.join(d, "x.gif"))
    assert sorted(os.listdir(d)) == ["anim.gif", "new"]


def test_render_refusals_carry_the_servers_reason(fed):
    c = fed["client"]
    with pytest.raises(occ4d.BadRequestError, match="layer key 42 is not in the map"):
        c.render(layers=[42])
    with pytest.raises(occ4d.BadRequestError, match="movie"):
        c.render(mode="movie")


def test_streamed_export_returns_pcd_bytes_per_layer(fed):
    c, keys = fed["client"], fed["keys"]
    layers = c.export(layers=[0, 2], relative=True, formats=["pcd_binary", "pcd_ascii"], stream=True)
    assert os.listdir(fed["export_dir"]) == [], "stream mode must not write on the server"
    # relative=True: the keys are the layers' offsets from the present (issue 28 item 6).
    assert sorted((l["key"], l["format"]) for l in layers) == [
        (0, "pcd_ascii"), (0, "pcd_binary"), (2, "pcd_ascii"), (2, "pcd_binary")]
    for l in layers:
        assert l["t"] == pytest.approx(10.0 + 0.5 * l["key"])
        assert isinstance(l["bytes"], bytes) and "path" not in l
        head = l["bytes"][:600]
        assert b"FIELDS x y z label probability flow_x flow_y flow_z t" in head
        assert (b"DATA ascii" if l["format"] == "pcd_ascii" else b"DATA binary") in head
    # The car, 16 cells, 4 m further at relative key 2 (two steps later), in the world frame.
    ascii_layers = {l["key"]: ascii_points(l["bytes"]) for l in layers if l["format"] == "pcd_ascii"}
    assert len(ascii_layers[0]) == 16
    assert np.allclose(sorted(set(ascii_layers[0][:, 0])), EGO_X + np.array([2.25, 2.75, 3.25, 3.75]))
    assert np.allclose(sorted(set(ascii_layers[2][:, 0])), EGO_X + np.array([6.25, 6.75, 7.25, 7.75]))
    # ego=True: the same points in the newest ego frame.
    ego = c.export(layers=[0], relative=True, ego=True, formats=["pcd_ascii"], stream=True)
    assert np.allclose(ascii_points(ego[0]["bytes"]), ascii_layers[0] - [EGO_X, 0.0, 0.0])
    # Every format streams (PLY and the octrees too), keyed absolutely without relative.
    other = c.export(layers=[keys[0]], formats=["ply", "ot"], stream=True)
    assert [(l["key"], l["format"]) for l in other] == [(keys[0], "ply_binary"), (keys[0], "ot")]
    assert other[0]["bytes"].startswith(b"ply\nformat binary_little_endian")
    assert other[1]["bytes"].startswith(b"# Octomap OcTree file")
    with pytest.raises(ValueError, match="out is where stream=True writes"):
        c.export(out=tempfile.mkdtemp())


def test_streamed_files_are_named_as_the_cli_names_them(fed):
    cli = os.environ.get("OCC4D_CLI_EXE")
    assert cli and os.path.exists(cli), "OCC4D_CLI_EXE must name the occ4d CLI (ctest sets it)"
    c = fed["client"]
    for formats, prefix in ((["pcd"], ""), (["pcd_binary", "pcd_binary_compressed"], "run1/")):
        py_dir, cli_dir = tempfile.mkdtemp(prefix="occ4d_py_"), tempfile.mkdtemp(prefix="occ4d_cli_")
        layers = c.export(layers=[0, 1], relative=True, formats=formats, prefix=prefix, stream=True, out=py_dir)
        run = subprocess.run([cli, "--domain", str(DOMAIN), "export", "--layers", "0,1", "--relative",
                              "--format", ",".join(formats), "--prefix", prefix, "--stream", "--out", cli_dir],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stdout + run.stderr

        def files(root):
            return sorted(os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root) for f in fs)
        assert files(py_dir) == files(cli_dir) and len(files(py_dir)) == 2 * len(formats)
        for l in layers:
            rel = os.path.relpath(l["path"], py_dir)
            assert open(l["path"], "rb").read() == l["bytes"] == open(os.path.join(cli_dir, rel), "rb").read()
    assert files(py_dir)[0].startswith("run1/layer_+") and "_pcd_binary_compressed.pcd" in " ".join(files(py_dir))


def test_export_writes_every_format_under_a_prefix(fed):
    c, keys = fed["client"], fed["keys"]
    files = c.export(layers=[keys[1]], ego=True, formats=["pcd_ascii", "ply_ascii", "bt", "ot"], prefix="run2/",
                     timeout=120.0)
    assert len(files) == 4 and all(f.startswith("run2/") for f in files), files
    assert sorted(os.path.splitext(f)[1] for f in files) == [".bt", ".ot", ".pcd", ".ply"]
    for f in files:
        assert os.path.getsize(os.path.join(fed["export_dir"], f)) > 0, f
    pcd = open(os.path.join(fed["export_dir"], [f for f in files if f.endswith(".pcd")][0]), "rb").read()
    assert ascii_points(pcd)[:, 0].max() < 10.0  # ego frame: the car is a few metres ahead
    with pytest.raises(occ4d.BadRequestError, match="name_prefix '../escape' is refused"):
        c.export(prefix="../escape")
