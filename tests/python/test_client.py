# The occ4d Python module against a real occ4d-server: forecasts in as NumPy arrays, every
# Client call, and server errors as exceptions with the server's reason.
import os

import numpy as np
import pytest

import occ4d
from conftest import GRID, car_step, wait_fused


@pytest.fixture(scope="module")
def fed(server):
    """The server after one forecast: a car at x = 2..4 m now, moving +2 m per step."""
    pub = occ4d.FramePublisher(domain=server["domain"], timeout=20.0, source_id="pytest")
    assert pub.wait_for_server(20.0)
    client = occ4d.Client(domain=server["domain"], timeout=20.0)
    steps = [car_step(24 + 4 * j) for j in range(4)]  # cells 24.. -> x = 2.0 .. 4.0 m at j = 0
    seq = pub.publish_forecast(stamp=10.0, T_world_ego=np.eye(4), grid=GRID, steps=steps)
    assert seq == 0
    wait_fused(client, 1)
    return {"pub": pub, "client": client, **server}


def test_occupancy_numpy_in_and_out(fed):
    c = fed["client"]
    pts = np.array([[2.25, 0.25, 0.25], [-8.0, -8.0, 0.0], [50.0, 50.0, 0.0]])
    a = c.occupancy(pts, t=0.0)
    assert a["state"].dtype == np.uint8 and a["state"].shape == (3,)
    assert list(a["state"]) == [occ4d.OCCUPIED, occ4d.FREE, occ4d.UNKNOWN]
    assert a["cls"][0] == 4 and a["probability"][0] > 0.5
    # The car is 2 m further one step (0.5 s) later.
    b = c.occupancy(np.array([[4.25, 0.25, 0.25], [2.25, 0.25, 0.25]]), t=0.5)
    assert list(b["state"]) == [occ4d.OCCUPIED, occ4d.FREE]


def test_box_and_flow(fed):
    c = fed["client"]
    box = c.box([0, -1, -1], [6, 1, 1], t=0.0)
    assert box["centers"].shape == (16, 3) and not box["truncated"]
    assert np.all(box["cls"] == 4)
    assert np.allclose(sorted(set(box["centers"][:, 0])), [2.25, 2.75, 3.25, 3.75])
    f = c.flow(np.array([[2.25, 0.25, 0.25]]), t=0.0, follow=0.5)
    assert f["state"][0] == occ4d.OCCUPIED
    assert np.allclose(f["flow"][0], [-1.0, 0.0, 0.0], atol=1e-3)
    assert f["flow"].shape == (1, 3) and f["velocity"].shape == (1, 3)


def test_status(fed):
    s = fed["client"].status()
    assert s["frames_fused"] >= 1 and s["newest_stamp"] == pytest.approx(10.0)
    assert s["T_world_ego"].shape == (4, 4) and len(s["layers"]) >= 4


def test_plan_and_check(fed):
    c = fed["client"]
    p = c.plan(command="forward", horizon=3, top_k=2, speed=3.0)
    wp = p["best"]["waypoints"]
    assert wp.shape == (3, 7) and p["candidates_evaluated"] > 0
    assert np.allclose(wp[:, 0], [0.5, 1.0, 1.5])
    assert len(p["alternatives"]) <= 2
    # A trajectory straight through the car collides; one far to the side does not.
    t = np.array([0.5, 1.0, 1.5])
    through = np.stack([t, np.array([3.0, 5.0, 7.0]), np.zeros(3)], axis=1)
    aside = np.stack([t, np.array([-1.0, -2.0, -3.0]), np.full(3, -8.0)], axis=1)
    out = c.check(np.stack([through, aside]), speed=3.0)
    assert len(out) == 2
    assert out[0]["waypoints"][:, 5].any() and out[0]["first_collision_t"] is not None
    assert not out[1]["waypoints"][:, 5].any()
    # Both name the server's planner (a learned one on 3 layers says it fell back to the cost).
    name = p["planner"].split(" (")[0]
    assert name in ("learned", "ego-speed", "reference"), p["planner"]
    assert isinstance(out, occ4d.CheckResult) and isinstance(out, list)
    assert out.planner.split(" (")[0] == name
    assert out.learned_scores.dtype == np.float64 and out.learned_scores.shape in ((0,), (2,))


def test_export_writes_files(fed):
    files = fed["client"].export(layers=[0], relative=True, formats=["pcd", "ply"])
    assert len(files) == 2
    for f in files:
        assert os.path.exists(os.path.join(fed["export_dir"], f)), f


def test_server_errors_are_exceptions_with_the_reason(fed):
    c = fed["client"]
    with pytest.raises(occ4d.BadRequestError, match="unknown export format 'las'"):
        c.export(formats=["las"])
    # Nothing to answer from yet (no observation for a rollout): NotReadyError, an occ4d.Error.
    with pytest.raises(occ4d.NotReadyError, match="not ready: rollout needs observations"):
        c.rollout(steps=2)
    assert issubclass(occ4d.NotReadyError, occ4d.Error)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        c.occupancy(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="outside the grid"):
        fed["pub"].publish_forecast(stamp=11.0, T_world_ego=np.eye(4), grid=GRID,
                                    steps=[{"semantics": np.array([[99, 0, 0, 4]])}])


def test_a_frame_the_server_would_refuse_is_refused_before_sending(fed):
    c = fed["client"]
    before = c.status()["frames_rejected"]
    bad = car_step(10)
    bad["probability"][0] = 1.5  # outside [0, 1]: the server would refuse the whole frame
    with pytest.raises(occ4d.BadRequestError, match="probability_out_of_range"):
        fed["pub"].publish_forecast(stamp=12.0, T_world_ego=np.eye(4), grid=GRID, steps=[bad])
    # Nothing was sent: the next frame is fused, and the server refused nothing.
    n = c.status()["frames_fused"]
    fed["pub"].publish_forecast(stamp=12.0, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(10)])
    wait_fused(c, n + 1)
    assert c.status()["frames_rejected"] == before


def test_no_server_raises(server):
    with pytest.raises(occ4d.NoServerError):
        occ4d.Client(domain=195, timeout=0.3)
