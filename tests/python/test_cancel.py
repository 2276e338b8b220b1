# occ4d.CancelToken (issue 28 "Python on par": the C++ client's cancel): a plan, check or rollout
# waiting in one Python thread is cancelled from another, queued or running, and Ctrl-C cancels
# a running call. The server has one planning worker, so a long rollout holds it while a second
# request queues; every wait is on the server's own counts (status planning_queued / _running),
# not on this machine's speed. Domain 156.
import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

import occ4d
from conftest import running_server, wait_until

DOMAIN = 156
# 512 x 512 x 40 cells of 0.2 m: a 50-step rollout over 12 layers takes about a second on a fast
# machine, a thousand times what a status round trip takes.
FINE = {"origin": [-51.2, -51.2, -5.0], "voxel_size": [0.2, 0.2, 0.2], "dims": [512, 512, 40]}
LONG_ROLLOUT = dict(steps=50, horizon=12, speed=5.0)


def observed_car(i):
    """A 20 x 10 x 4 cell car, 0.8 m further in x at each observation."""
    cells = np.array([[x, y, z] for x in range(300 + 4 * i, 320 + 4 * i) for y in range(250, 260) for z in range(25, 29)])
    return {"semantics": np.hstack([cells, np.full((len(cells), 1), 4)])}


@pytest.fixture(scope="module")
def planning():
    """The server after six observations, forecasting itself; a client with long timeouts."""
    with running_server(DOMAIN, "plan_threads=1", "requests.max_rollout_steps=50") as s:
        pub = occ4d.FramePublisher(domain=DOMAIN, timeout=30.0, source_id="cancel")
        for i in range(6):
            pub.publish_observation(stamp=0.5 * i, T_world_ego=np.eye(4), grid=FINE, arrays=observed_car(i))
        client = occ4d.Client(domain=DOMAIN, timeout=120.0)
        wait_until("the server forecasts from the observations", lambda: client.status()["newest_stamp"] >= 2.5)
        yield dict(s, client=client)


def wait_planning(client, queued, running, what):
    def seen():
        s = client.status()
        return (s["planning_queued"], s["planning_running"]) == (queued, running)
    wait_until(what, seen)


def cancelled_counts(client):
    s = client.status()
    return s["cancelled_queued"], s["cancelled_running"]


class Call(threading.Thread):
    """Runs fn() in its own thread; keeps what it returned or raised."""

    def __init__(self, fn):
        super().__init__(daemon=True)
        self.fn, self.result, self.error = fn, None, None
        self.start()

    def run(self):
        try:
            self.result = self.fn()
        except BaseException as e:  # noqa: B902 - handed to the test thread
            self.error = e

    def outcome(self):
        self.join(120)
        assert not self.is_alive(), "the call did not return within 120 s"
        return self.error if self.error is not None else self.result


def test_a_token_cancels_a_queued_and_a_running_call_from_another_thread(planning):
    c = planning["client"]
    wait_planning(c, 0, 0, "no planning work left")
    before = cancelled_counts(c)
    running_token, queued_token = occ4d.CancelToken(), occ4d.CancelToken()
    # The GIL is free while a call waits: this thread polls status and cancels meanwhile.
    running = Call(lambda: c.rollout(**LONG_ROLLOUT, cancel=running_token))
    wait_planning(c, 0, 1, "the long rollout runs")
    queued = Call(lambda: c.plan(command="forward", cancel=queued_token))
    wait_planning(c, 1, 1, "the plan queues behind the rollout")
    queued_token.cancel()
    assert queued_token.cancelled() and not running_token.cancelled()
    err = queued.outcome()
    assert isinstance(err, occ4d.CancelledError), repr(err)
    assert "dropped it before it ran" in str(err)
    running_token.cancel()
    err = running.outcome()
    assert isinstance(err, occ4d.CancelledError), repr(err)
    assert "stops it (it was running)" in str(err)
    wait_until("both cancels are counted", lambda: sum(cancelled_counts(c)) >= sum(before) + 2)
    assert cancelled_counts(c) == (before[0] + 1, before[1] + 1)
    # The server plans on.
    assert len(c.rollout(steps=2, speed=5.0)["steps"]) == 2


def test_a_cancelled_token_stops_every_planning_call(planning):
    c = planning["client"]
    wait_planning(c, 0, 0, "no planning work left")
    # Behind a running rollout, so that no answer can come before the cancel is seen (a call
    # whose answer is already there returns it, as in C++).
    blocker_token = occ4d.CancelToken()
    blocker = Call(lambda: c.rollout(**LONG_ROLLOUT, cancel=blocker_token))
    wait_planning(c, 0, 1, "the long rollout runs")
    token = occ4d.CancelToken()
    assert not token.cancelled()
    token.cancel()
    trajectory = np.array([[[0.5, 1.0, 0.0], [1.0, 2.0, 0.0]]])
    for call in (lambda: c.plan(cancel=token), lambda: c.check(trajectory, cancel=token),
                 lambda: c.rollout(steps=2, cancel=token)):
        with pytest.raises(occ4d.CancelledError, match="dropped it before it ran"):
            call()
    blocker_token.cancel()
    assert isinstance(blocker.outcome(), occ4d.CancelledError)
    # None (the default) cancels nothing.
    assert len(c.check(trajectory, cancel=None)) == 1


CTRL_C_SCRIPT = """
import sys, occ4d
c = occ4d.Client(domain=%d, timeout=120.0)
print("calling", flush=True)
try:
    c.rollout(steps=%d, horizon=%d, speed=%f)
    print("rollout finished")
except KeyboardInterrupt:
    print("KeyboardInterrupt")
""" % (DOMAIN, LONG_ROLLOUT["steps"], LONG_ROLLOUT["horizon"], LONG_ROLLOUT["speed"])


def test_ctrl_c_cancels_a_running_call(planning):
    c = planning["client"]
    wait_planning(c, 0, 0, "no planning work left")
    before = cancelled_counts(c)
    proc = subprocess.Popen([sys.executable, "-c", CTRL_C_SCRIPT], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    try:
        assert proc.stdout.readline().strip() == "calling"
        wait_planning(c, 0, 1, "the subprocess's rollout runs")
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "KeyboardInterrupt" in out, out
    # The server was asked to drop the work: it stopped the rollout before its next step.
    wait_until("the cancel is counted", lambda: cancelled_counts(c)[1] >= before[1] + 1)
    assert cancelled_counts(c) == (before[0], before[1] + 1)


def test_rollout_takes_the_plan_options(planning):
    c = planning["client"]
    r = c.rollout(steps=3, command="left", horizon=3, speed=5.0, curvature=0.02, length=5.0, width=2.0)
    assert len(r["steps"]) == 3 and all(s["plan"]["waypoints"].shape == (3, 7) for s in r["steps"])
    assert r["executed"].shape[1] == 7 and r["planner"]
    with pytest.raises(occ4d.BadRequestError, match="width in \\(0, 5\\] m"):
        c.rollout(steps=2, width=6.0)
    with pytest.raises(ValueError, match="command must be 'left', 'forward', 'right' or 'none'"):
        c.rollout(steps=2, command="up")
