# occ4d.FramePublisher (issues 28 and 30): frames published before discovery are delivered,
# observed_mask is read and checked, a failed publish uses no sequence number, wrong types and
# shapes raise TypeError / ValueError naming the argument, and frames the server would refuse are
# refused here with its reason, quoting the value sent.
import subprocess
import sys

import numpy as np
import pytest

import occ4d
from conftest import GRID, car_step, wait_fused

CELLS = 40 * 40 * 8


def test_publish_right_after_construction_is_delivered(server):
    # The first DDS entity of this module's server's life, no wait_for_server: publish waits for
    # the server's reader (the README's snippet does exactly this).
    steps = [car_step(24)]
    pub = occ4d.FramePublisher(domain=server["domain"], timeout=30.0, source_id="early")
    assert pub.publish_forecast(stamp=10.0, T_world_ego=np.eye(4), grid=GRID, steps=steps) == 0
    client = occ4d.Client(domain=server["domain"], timeout=20.0)
    wait_fused(client, 1)
    server["pub"], server["client"] = pub, client


@pytest.fixture()
def fed(server):
    if "client" not in server:
        test_publish_right_after_construction_is_delivered(server)
    return server


def test_without_a_server_publish_raises_and_keeps_the_sequence():
    pub = occ4d.FramePublisher(domain=195, timeout=0.3, source_id="alone")
    with pytest.raises(occ4d.NoServerError, match="forecast frame 0 not sent.*domain 195"):
        pub.publish_forecast(stamp=1.0, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(2)])
    assert pub.next_sequence == 0


def test_all_zero_observed_mask_leaves_unlisted_cells_unknown(fed):
    c = fed["client"]
    pub = occ4d.FramePublisher(domain=fed["domain"], timeout=20.0, source_id="masked")
    n = c.status()["frames_fused"]
    # Nothing observed but the listed car: the rest of this layer is unknown, not free.
    step = dict(car_step(10), observed_mask=np.zeros((CELLS + 7) // 8, np.uint8))
    pub.publish_forecast(stamp=12.0, T_world_ego=np.eye(4), grid=GRID, steps=[step])
    # Half the grid observed (x < 0), as one bool per cell: free there, unknown in the other half.
    seen = np.zeros((40, 40, 8), bool)
    seen[:20] = True
    pub.publish_forecast(stamp=13.0, T_world_ego=np.eye(4), grid=GRID, steps=[{"semantics": np.zeros((0, 4), int),
                                                                                  "observed_mask": seen}])
    wait_fused(c, n + 2)
    car = [-4.75, 0.25, 0.25]  # cell 10, 20, 4
    a = c.occupancy(np.array([car, [-8.0, -8.0, 0.0], [8.0, 8.0, 0.0]]), t=12.0, relative=False)
    assert list(a["state"]) == [occ4d.OCCUPIED, occ4d.UNKNOWN, occ4d.UNKNOWN]
    b = c.occupancy(np.array([[-8.0, -8.0, 0.0], [8.0, 8.0, 0.0]]), t=13.0, relative=False)
    assert list(b["state"]) == [occ4d.FREE, occ4d.UNKNOWN]


def test_observed_mask_of_the_wrong_length_is_refused(fed):
    pub = occ4d.FramePublisher(domain=fed["domain"], timeout=20.0, source_id="short-mask")
    for mask in (np.zeros(5, np.uint8), b"\xff" * ((CELLS + 7) // 8 + 1)):
        with pytest.raises(occ4d.BadRequestError, match="size_mismatch.*observed_mask has"):
            pub.publish_forecast(stamp=14.0, T_world_ego=np.eye(4), grid=GRID,
                                 steps=[dict(car_step(10), observed_mask=mask)])
    with pytest.raises(ValueError, match=r"observed_mask'\] of bools needs one per cell \(12800\)"):
        pub.publish_forecast(stamp=14.0, T_world_ego=np.eye(4), grid=GRID,
                             steps=[dict(car_step(10), observed_mask=np.ones(100, bool))])
    with pytest.raises(TypeError, match=r"observed_mask'\] must be packed uint8 bytes"):
        pub.publish_forecast(stamp=14.0, T_world_ego=np.eye(4), grid=GRID,
                             steps=[dict(car_step(10), observed_mask=np.ones(1600, np.float32))])
    assert pub.next_sequence == 0


def test_a_failed_publish_uses_no_sequence_number(fed):
    c = fed["client"]
    pub = occ4d.FramePublisher(domain=fed["domain"], timeout=20.0, source_id="gapless")
    n = c.status()["frames_fused"]
    assert pub.publish_forecast(stamp=15.0, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(10)]) == 0
    with pytest.raises(ValueError, match="outside the grid"):
        pub.publish_forecast(stamp=15.5, T_world_ego=np.eye(4), grid=GRID,
                             steps=[{"semantics": np.array([[99, 0, 0, 4]])}])
    bad = car_step(10)
    bad["probability"][0] = 1.5
    with pytest.raises(occ4d.BadRequestError, match="probability_out_of_range.*probability 1.5 is outside"):
        pub.publish_forecast(stamp=15.5, T_world_ego=np.eye(4), grid=GRID, steps=[bad])
    assert pub.next_sequence == 1
    assert pub.publish_forecast(stamp=16.0, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(11)]) == 1
    wait_fused(c, n + 2)
    s = c.status()
    assert s["rejected"].get("dropped", 0) == 0, "a frame never sent was counted as lost"
    assert s["frames_rejected"] == 0


def test_messages_quote_the_class_sent(fed):
    pub = fed["pub"]
    for label, quoted in ((260, "class 260 is not"), (-1, "class -1 is not"), (17, "class 17 is not"),
                          (0, "class 0 \\(free\\)")):
        step = car_step(10, label=label)
        with pytest.raises(occ4d.BadRequestError, match="unknown_class.*" + quoted) as e:
            pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID, steps=[step])
        if label != 0:
            assert "free" not in str(e.value) and "255" not in str(e.value), str(e.value)


def test_cell_indices_beyond_the_grid_or_uint32_are_refused_not_wrapped(fed):
    pub = fed["pub"]
    big = np.array([[2**32 + 10, 2**32 + 10, 2**33 + 15, 4]], np.int64)
    with pytest.raises(ValueError, match=r"cell \(4294967306, 4294967306, 8589934607\) is outside the grid 40x40x8"):
        pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID, steps=[{"semantics": big}])
    with pytest.raises(ValueError, match="beyond any index"):
        pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID,
                             steps=[{"semantics": np.array([[2**63 + 5, 0, 0, 4]], np.uint64)}])
    with pytest.raises(ValueError, match="within int64"):
        pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID, steps=[{"semantics": [[2**70, 0, 0, 4]]}])
    flow = car_step(10)
    flow["flow"] = flow["flow"].astype(np.float64)  # float32 would round 2^32 + 10 itself
    flow["flow"][0, 0] = 2**32 + 10
    with pytest.raises(ValueError, match=r"\['flow'\] row 0 cell \(4294967306, "):
        pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID, steps=[flow])


def test_fractional_cell_indices_are_refused(fed):
    pub = fed["pub"]
    with pytest.raises(ValueError, match=r"steps\[0\]\['semantics'\] must hold whole numbers.*element 0 is 10.5"):
        pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID,
                             steps=[{"semantics": np.array([[10.5, 20, 4, 4]])}])
    step = car_step(10)
    step["flow"][0, 1] = 19.25
    with pytest.raises(ValueError, match=r"\['flow'\] row 0: cell index 19.25 is not a whole number"):
        pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID, steps=[step])
    # Whole numbers in a float array are cells all the same.
    s = car_step(10)
    s["semantics"] = s["semantics"].astype(np.float64)
    assert pub.publish_forecast(stamp=17.0, T_world_ego=np.eye(4), grid=GRID, steps=[s]) >= 1


def test_wrong_types_and_shapes_raise_typed_errors_naming_the_argument(fed):
    pub = fed["pub"]
    seq = pub.next_sequence

    def publish(**kw):
        args = dict(stamp=18.0, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(10)])
        args.update(kw)
        pub.publish_forecast(**args)

    with pytest.raises(TypeError, match=r"grid\['dims'\] must be 3 integers \[nx, ny, nz\], got \[256.0, 40, 8\]"):
        publish(grid=dict(GRID, dims=[256.0, 40, 8]))
    with pytest.raises(ValueError, match=r"grid\['dims'\] must be 3 integers \[nx, ny, nz\], got shape \(2,\)"):
        publish(grid=dict(GRID, dims=[40, 40]))
    with pytest.raises(TypeError, match=r"grid\['origin'\] must be 3 numbers"):
        publish(grid=dict(GRID, origin=["a", "b", "c"]))
    with pytest.raises(ValueError, match="grid needs 'voxel_size'"):
        publish(grid={"origin": GRID["origin"], "dims": GRID["dims"]})
    with pytest.raises(TypeError, match="steps must be a list of dicts"):
        publish(steps=None)
    with pytest.raises(ValueError, match=r"steps\[0\]\['semantics'\] must have shape \(N, 4\).*got \(3,\)"):
        publish(steps=[{"semantics": np.array([1, 2, 3])}])
    with pytest.raises(TypeError, match=r"steps\[0\]\['semantics'\] must be .*dtype <U1 \(not integers\)"):
        publish(steps=[{"semantics": np.array([["a", "b", "c", "d"]])}])
    with pytest.raises(ValueError, match=r"steps\[0\]\['probability'\] must have shape \(16,\)"):
        publish(steps=[dict(car_step(10), probability=np.ones(3))])
    with pytest.raises(TypeError, match=r"steps\[0\]\['free_probability'\] must be a number, got str"):
        publish(steps=[dict(car_step(10), free_probability="low")])
    with pytest.raises(ValueError, match=r"steps\[0\]: unknown key 'observed-mask'"):
        publish(steps=[dict(car_step(10), **{"observed-mask": b""})])
    with pytest.raises(ValueError, match=r"T_world_ego must be a 4x4 matrix, got shape \(3, 3\)"):
        publish(T_world_ego=np.eye(3))
    with pytest.raises(occ4d.BadRequestError, match="size_mismatch: frame has no steps"):
        publish(steps=[])
    with pytest.raises(TypeError, match=r"arrays must be a dict"):
        pub.publish_observation(stamp=18.0, T_world_ego=np.eye(4), grid=GRID, arrays=[1, 2])
    assert pub.next_sequence == seq


@pytest.mark.parametrize("steps", ["[None]", "[5]", "['x']", "[[1, 2]]", "[{'semantics': None}]"])
def test_a_step_of_the_wrong_type_raises_instead_of_crashing(fed, steps):
    # In a child interpreter: before the fix these killed the interpreter (SIGSEGV).
    code = ("import numpy as np, occ4d\n"
            "pub = occ4d.FramePublisher(domain=%d, timeout=0.3)\n"
            "try:\n"
            "    pub.publish_forecast(stamp=1.0, T_world_ego=np.eye(4), grid=%r, steps=%s)\n"
            "except (TypeError, ValueError) as e:\n"
            "    print(type(e).__name__, e)\n" % (195, GRID, steps))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, (r.returncode, r.stdout, r.stderr)
    assert "steps[0]" in r.stdout, r.stdout


def test_the_servers_refusal_reaches_the_producer_with_its_reason(fed):
    # Time order per source is the server's to judge: the publisher cannot refuse it, the server's
    # verdict tells the producer (issue 28 item 1).
    pub = occ4d.FramePublisher(domain=fed["domain"], timeout=20.0, source_id="verdicts")
    present = fed["client"].status()["newest_stamp"]  # stamps near it: neither stale nor too far ahead
    ok = pub.publish_forecast(stamp=present + 1.0, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(4)])
    back = pub.publish_forecast(stamp=present + 0.5, T_world_ego=np.eye(4), grid=GRID, steps=[car_step(4)])
    assert pub.verdict(ok, timeout=60.0) == {"accepted": True, "reason": "", "message": ""}
    refused = pub.verdict(back, timeout=60.0)
    assert refused is not None and refused["accepted"] is False
    assert refused["reason"] == "time_backwards"
    assert "%.2f" % (present + 0.5) in refused["message"], refused["message"]
    assert pub.verdict(back + 1, timeout=0.2) is None  # never sent
    counts = pub.verdicts()
    assert (counts["accepted"], counts["refused"]) == (1, 1)
    assert "forecast frame 1 of 'verdicts': time_backwards" in counts["last_refusal"]
