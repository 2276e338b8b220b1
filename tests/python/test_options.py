# Every option of the C++ client's queries and planning calls, from Python (issue 28 "Python on
# par"): query frames and times (QueryTime), box max_voxels, flow follow, plan weights / top_k /
# horizon and the ego's size (EgoInput length, width), against a real occ4d-server. Domain 158.
import numpy as np
import pytest

import occ4d
from conftest import GRID, car_step, running_server, wait_fused

DOMAIN = 158
EGO_X = 100.0  # the ego's world x: ego-frame points are world points minus this


@pytest.fixture(scope="module")
def client():
    """A car 2..4 m ahead of an ego at world x = 100 m, 2 m further each 0.5 s step (t = 10 s)."""
    with running_server(DOMAIN):
        pub = occ4d.FramePublisher(domain=DOMAIN, timeout=30.0, source_id="options")
        pose = np.eye(4)
        pose[0, 3] = EGO_X
        pub.publish_forecast(stamp=10.0, T_world_ego=pose, grid=GRID, steps=[car_step(24 + 4 * j) for j in range(4)])
        c = occ4d.Client(domain=DOMAIN, timeout=30.0)
        wait_fused(c, 1)
        yield c


def test_query_frames_and_times(client):
    car_ego, car_world = [2.25, 0.25, 0.25], [EGO_X + 2.25, 0.25, 0.25]
    ego = client.occupancy(np.array([car_ego, car_world]), ego=True)
    assert list(ego["state"]) == [occ4d.OCCUPIED, occ4d.UNKNOWN]
    world = client.occupancy(np.array([car_ego, car_world]))
    assert list(world["state"]) == [occ4d.UNKNOWN, occ4d.OCCUPIED]
    # Absolute time: t = 10.5 s is one step after the newest stamp.
    later = client.occupancy(np.array([[EGO_X + 4.25, 0.25, 0.25]]), t=10.5, relative=False)
    assert later["state"][0] == occ4d.OCCUPIED
    f = client.flow(np.array([[4.25, 0.25, 0.25]]), t=10.5, relative=False, ego=True, follow=0.5)
    assert f["state"][0] == occ4d.OCCUPIED and f["future_valid"][0]
    assert np.allclose(f["future_position"][0], [EGO_X + 5.75, 0.25, 0.25])  # world frame, 0.5 s on
    assert np.allclose(f["velocity"][0], [2.0, 0.0, 0.0])
    farther = client.flow(np.array([[4.25, 0.25, 0.25]]), t=0.5, ego=True, follow=1.0)
    assert farther["future_position"][0][0] > f["future_position"][0][0] + 1.0  # followed longer


def test_box_max_voxels_and_frame(client):
    full = client.box([EGO_X, -1, -1], [EGO_X + 6, 1, 1])
    assert len(full["centers"]) == 16 and not full["truncated"] and full["voxel_size"] == 0.5
    assert full["t_abs"] == pytest.approx(10.0)
    cut = client.box([EGO_X, -1, -1], [EGO_X + 6, 1, 1], max_voxels=5)
    assert cut["truncated"] and len(cut["centers"]) == 5
    later = client.box([EGO_X, -1, -1], [EGO_X + 8, 1, 1], t=11.0, relative=False)
    assert later["t_abs"] == pytest.approx(11.0) and later["centers"][:, 0].min() == pytest.approx(EGO_X + 6.25)
    with pytest.raises(occ4d.BadRequestError, match="box queries take world-frame corners"):
        client.box([0, -1, -1], [6, 1, 1], ego=True)


def test_plan_weights_top_k_and_horizon(client):
    default = client.plan(speed=3.0, top_k=5, horizon=2)
    assert len(default["alternatives"]) == 5 and default["best"]["waypoints"].shape == (2, 7)
    assert default["best"]["cost"]["total"] > 0
    # Weights scale the cost terms: all zero = every trajectory costs nothing.
    zero = client.plan(speed=3.0, weights={name: 0.0 for name in occ4d.COST_WEIGHT_NAMES})
    assert zero["best"]["cost"]["total"] == 0.0
    # A weight not named keeps the planner's reference value.
    progress = client.plan(speed=3.0, weights={"progress": 0.0})
    assert progress["best"]["cost"]["progress"] == 0.0 and progress["best"]["cost"]["road"] != 0.0
    with pytest.raises(ValueError, match="unknown cost weight 'speed' \\(safety, headway, road, volume, comfort, progress\\)"):
        client.plan(weights={"speed": 1.0})
    assert occ4d.COST_WEIGHT_NAMES == ("safety", "headway", "road", "volume", "comfort", "progress")


def test_ego_size_reaches_the_planner(client):
    t = np.array([0.5, 1.0, 1.5])
    beside = np.stack([t, [3.0, 5.0, 7.0], np.full(3, -2.5)], axis=1)  # 2.5 m right of the car's centre line
    behind = np.stack([t, [-3.0, -4.0, -5.0], np.zeros(3)], axis=1)  # backing away from it
    narrow, wide = client.check(beside[None], speed=3.0), client.check(beside[None], speed=3.0, width=5.0)
    assert not narrow[0]["waypoints"][:, 5].any() and wide[0]["waypoints"][:, 5].all()
    short, long = client.check(behind[None], speed=3.0, length=4.0), client.check(behind[None], speed=3.0, length=30.0)
    assert not short[0]["waypoints"][:, 5].any() and long[0]["waypoints"][:, 5].all()
    with pytest.raises(occ4d.BadRequestError, match="width in \\(0, 5\\] m"):
        client.plan(speed=3.0, width=6.0)
    plan = client.plan(speed=3.0, horizon=3, length=30.0, width=5.0, curvature=0.05)
    assert plan["best"]["waypoints"].shape == (3, 7)


def test_client_and_source_ids(client):
    named = occ4d.Client(domain=DOMAIN, timeout=30.0, client_id="py-options.1")
    assert named.id == "py-options.1" and named.status()["frames_fused"] >= 1
    assert client.id and client.id != named.id  # generated: <host>-<pid>-<random>
    with pytest.raises(occ4d.BadRequestError, match="client_id"):
        occ4d.Client(domain=DOMAIN, timeout=30.0, client_id="no spaces")
    pub = occ4d.FramePublisher(domain=DOMAIN, timeout=30.0, source_id="second-source")
    assert pub.source_id == "second-source" and pub.next_sequence == 0


def test_state_names():
    assert [occ4d.state_name(s) for s in (occ4d.UNKNOWN, occ4d.FREE, occ4d.OCCUPIED, 7)] == [
        "unknown", "free", "occupied", "invalid"]


# issue 30 "Smaller": Client(timeout=inf) failed "within -9223372036854775808 ms" (inf went through
# llround unchecked). Every timeout argument is a finite number of seconds up to 24 h, refused at
# once with a ValueError that names the argument and the range (no server needed).
@pytest.mark.parametrize("bad", [float("inf"), float("-inf"), float("nan"), -1.0, 0.0, 1e300, 86400.5])
def test_timeouts_that_are_not_finite_or_out_of_range_are_refused(bad):
    with pytest.raises(ValueError, match=r"^timeout must be a finite number of seconds, above 0 to 86400 \(24 h\), got "):
        occ4d.Client(domain=DOMAIN, timeout=bad)
    with pytest.raises(ValueError, match=r"^timeout must be a finite number of seconds"):
        occ4d.FramePublisher(domain=DOMAIN, timeout=bad)


@pytest.mark.parametrize("bad", [float("inf"), float("nan"), -0.5, 1e300])
def test_connect_and_wait_timeouts_are_checked_too(bad):
    with pytest.raises(ValueError, match=r"^connect_timeout must be a finite number of seconds, 0 to 86400"):
        occ4d.Client(domain=DOMAIN, timeout=1.0, connect_timeout=bad)
    pub = occ4d.FramePublisher(domain=DOMAIN, timeout=1.0, source_id="timeouts")
    with pytest.raises(ValueError, match=r"^timeout must be a finite number of seconds, 0 to 86400"):
        pub.wait_for_server(timeout=bad)
    with pytest.raises(ValueError, match=r"^timeout must be a finite number of seconds, 0 to 86400"):
        pub.verdict(1, timeout=bad)
