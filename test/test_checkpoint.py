"""Checkpoint and restore of a segment (issue 12, part 1), without processes: SegmentController.state() /
restore() and the checkpoint message (fcp_common.ros.walk_msgs) a segment writes to its checkpoint file."""
import numpy as np
import pytest

from fcp_common import names
from fcp_common.robot import load_robot
from fcp_common.ros import walk_msgs
from fcp_common.scenario import load_scenario
from fcp_planner.plan import make_plan
from fcp_segment.controller import STATE_SIZE, SegmentController
from fcp_segment.gait import DESCEND, SWING_UP, WAIT
from fcp_segment.kinematic_walk import KinematicWalk


def _fresh(plan, s):
    return SegmentController(plan.robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                             plan.initial_cp[s - 1], u0_all=plan.u0)


class _Twin:
    """Stands in for one controller of a KinematicWalk: the unbroken controller answers, and from tick
    `restore_at` on a second controller, restored from the first one's state() of the tick before, is stepped on
    the very same inputs; every output and state is compared bit for bit."""

    def __init__(self, plan, s, restore_at):
        self.plan, self.s, self.restore_at = plan, s, restore_at
        self.orig = _fresh(plan, s)
        self.restored = None
        self.tick = 0
        self.compared = 0
        self.modes_at_restore = None

    def __getattr__(self, name):            # legs, missing_cp_lookups ... of the unbroken controller
        return getattr(self.__dict__["orig"], name)

    def step(self, inp):
        if self.tick == self.restore_at:
            self.restored = _fresh(self.plan, self.s)
            self.restored.restore(self.orig.state())
            self.modes_at_restore = {side: leg.mode for side, leg in self.orig.legs.items()}
        out = self.orig.step(inp)
        if self.restored is not None:
            twin = self.restored.step(inp)
            assert np.array_equal(out.q_target, twin.q_target), (self.s, self.tick)
            assert np.array_equal(out.frames, twin.frames) and np.array_equal(out.gait, twin.gait), (self.s, self.tick)
            assert np.array_equal(self.orig.state(), self.restored.state()), (self.s, self.tick)
            self.compared += 1
        self.tick += 1
        return out


@pytest.fixture(scope="module")
def plan3():
    return make_plan(load_robot(segments=3), load_scenario("straight"))


def test_state_round_trip_and_layout(plan3):
    c = _fresh(plan3, 2)
    v = c.state()
    assert v.dtype == np.float64 and v.shape == (STATE_SIZE,)
    d = _fresh(plan3, 2)
    d.restore(v)
    assert np.array_equal(d.state(), v)
    with pytest.raises(ValueError, match="segment 2 given to segment 3"):
        _fresh(plan3, 3).restore(v)
    with pytest.raises(ValueError, match="expected"):
        d.restore(v[:-1])
    bad = v.copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        d.restore(bad)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_controller_restored_mid_walk_answers_bit_identically(plan3, seed):
    """Every controller of an S = 3 kinematic walk is restored at a seeded random tick (and, seed 0, at a tick where
    a leg swings); from there on the restored copy and the unbroken controller give bit-identical outputs."""
    rng = np.random.default_rng(seed)
    walk = KinematicWalk(plan3)
    n_ticks = int(10.0 / names.CONTROL_DT)
    at = {s: int(rng.integers(20, n_ticks)) for s in range(1, 4)}
    walk.ctrl = {s: _Twin(plan3, s, at[s]) for s in range(1, 4)}
    res = walk.run(max_time=12.0)
    assert res.ticks > max(at.values())
    for s, tw in walk.ctrl.items():
        assert tw.compared == res.ticks - at[s], s
        print(f"seg{s}: restored at tick {at[s]} (modes {tw.modes_at_restore}), {tw.compared} ticks bit-identical")


def test_restored_state_matters(plan3):
    """A restart without the checkpoint would answer differently: restoring a mid-swing state changes the output."""
    walk = KinematicWalk(plan3)
    seen = set()
    modes = {}
    orig_step = walk.ctrl[2].step

    def spy(inp, c=walk.ctrl[2]):
        m = tuple(leg.mode for leg in c.legs.values())
        if any(x in (SWING_UP, WAIT, DESCEND) for x in m) and not modes:
            fresh = _fresh(plan3, 2)
            copy = _fresh(plan3, 2)
            copy.restore(c.state())
            modes["differ"] = not np.array_equal(fresh.step(inp).q_target, copy.step(inp).q_target)
        seen.add(m)
        return orig_step(inp)

    walk.ctrl[2].step = spy
    walk.run(max_time=6.0)
    assert modes.get("differ") is True, seen


def test_checkpoint_message_round_trip(plan3):
    c = _fresh(plan3, 3)
    state = c.state()
    q = np.array([0.1, -0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]) / 3.0
    frames = np.stack([np.eye(4)] * 3)
    frames[2, :3, 3] = [-0.2, 1e-17, 0.3]
    gait = np.array([4, 7, 1, -1])
    msg = walk_msgs.checkpoint_msg(41, state, q, frames, gait, pid=4242, readers=(2, 3))
    k, st2, q2, fr2, g2, pid, readers = walk_msgs.checkpoint_from_msg(msg)
    assert k == 41 and pid == 4242 and list(readers) == [2, 3]
    assert np.array_equal(st2, state) and np.array_equal(q2, q)
    assert np.array_equal(fr2, frames)
    assert np.array_equal(g2, gait) and g2.dtype.kind == "i"
    msg.data = list(msg.data)[:-1]
    with pytest.raises(walk_msgs.MessageError):
        walk_msgs.checkpoint_from_msg(msg)
