"""The input checks of fcp_common.inputs (pure): each rule with a good and a bad message, the rate-limited
warnings, the graph rules; and the /rejected_messages layout (walk_msgs) through the metrics."""
import math

import numpy as np
import pytest

from fcp_common import inputs
from fcp_common.inputs import Rejected


def test_ticks_answered_ahead_and_second_are_rejected():
    inputs.check_tick(5, 5, 25, held={6})
    inputs.check_tick(25, 5, 25)
    with pytest.raises(Rejected, match="already answered"):
        inputs.check_tick(4, 5, 25)
    with pytest.raises(Rejected, match="far ahead"):
        inputs.check_tick(26, 5, 25)
    with pytest.raises(Rejected, match="second message for tick 6"):
        inputs.check_tick(6, 5, 25, held={6})
    inputs.check_tick(-10 ** 9, None, None)          # real time: unbounded


def test_frames_finite_unit_quaternions_and_plausible_distances():
    pos = np.array([[0.1, -0.3, -0.2], [0.1, 0.3, -0.2], [0.4, 0.0, 0.0]])
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    inputs.check_frames(pos, quat)
    bad = pos.copy()
    bad[1, 2] = math.nan
    with pytest.raises(Rejected, match="non-finite"):
        inputs.check_frames(bad, quat)
    far = pos.copy()
    far[2] = [1000.0, 0.0, 0.0]
    with pytest.raises(Rejected, match="1e\\+03 m away"):
        inputs.check_frames(far, quat)
    with pytest.raises(Rejected, match="not a unit quaternion"):
        inputs.check_frames(pos, np.zeros((3, 4)))
    with pytest.raises(Rejected, match="2 poses, expected 3"):
        inputs.check_frames(pos[:2], quat[:2])


def test_frames_quaternion_check_at_once_decides_as_the_check_of_each_one():
    """check_poses tests all quaternions at once and asks check_quaternion only when one fails: right at the
    tolerance, on either side, and for a NaN, it must decide (and name the pose) as the check of each one does."""
    pos = np.zeros((3, 3))
    tol = inputs.QUAT_TOLERANCE
    for norm in (1.0, 1.0 + 0.999 * tol, 1.0 - 0.999 * tol, 1.0 + tol, 1.0 - tol, 1.0 + 1.001 * tol,
                 1.0 - 1.001 * tol, math.nan, math.inf):
        for bad in range(3):
            quat = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
            quat[bad] = [0.0, 0.6 * norm, 0.0, 0.8 * norm]
            try:
                inputs.check_quaternion(quat[bad], "q")
                one_ok = True
            except Rejected:
                one_ok = False
            try:
                inputs.check_frames(pos, quat)
                all_ok = True
            except Rejected as e:
                all_ok = False
                assert f"frame {bad} orientation" in str(e)
            assert all_ok == one_ok, (norm, bad)


def test_gait_modes_and_cp_indices():
    inputs.check_gait([4, 3, 1, -1], n_cps=10)
    for g, what in (([0, 3, 4, 5], "mode_R"), ([4, 11, 4, 5], "cp_R"), ([4, 3, 4, 0], "cp_L"),
                    ([4, 3, 4], "3 gait values")):
        with pytest.raises(Rejected, match=what):
            inputs.check_gait(g, n_cps=10)


def test_joint_targets_finite_and_within_the_limits():
    limits = {"a": (-1.0, 1.0), "b": (-2.9, -0.05)}
    inputs.check_targets({"a": 1.0, "b": -0.05}, limits)
    with pytest.raises(Rejected, match="non-finite"):
        inputs.check_targets({"a": math.nan}, limits)
    with pytest.raises(Rejected, match="outside its limits"):
        inputs.check_targets({"b": 0.0}, limits)
    with pytest.raises(Rejected, match="outside its limits"):
        inputs.check_targets({"a": 3.0}, limits)


def test_forces_quaternions_perception():
    inputs.check_forces([0.0, 120.0])
    with pytest.raises(Rejected):
        inputs.check_forces([math.inf, 0.0])
    with pytest.raises(Rejected, match="1 forces, expected 2"):
        inputs.check_forces([1.0])
    inputs.check_quaternion([0, 0, math.sin(0.2), math.cos(0.2)])
    with pytest.raises(Rejected):
        inputs.check_quaternion([0, 0, 0, math.nan])
    inputs.check_perception({3: np.array([0.5, 0.3, -0.2])}, n_cps=10)
    with pytest.raises(Rejected, match="index 11"):
        inputs.check_perception({11: np.zeros(3)}, n_cps=10)
    with pytest.raises(Rejected, match="non-finite"):
        inputs.check_perception({3: np.array([math.nan, 0, 0])}, n_cps=10)


def test_reject_counter_counts_every_one_and_warns_at_most_once_a_period():
    t = [0.0]
    c = inputs.RejectCounter(period=5.0, clock=lambda: t[0])
    texts = []
    for i in range(100):
        t[0] = i * 0.1                                   # 10 s of rejections at 10 per second
        texts.append(c.reject("/seg2/frames", "non-finite"))
    warned = [x for x in texts if x]
    assert c.counts == {"/seg2/frames": 100}
    assert len(warned) == 2                              # t = 0 and t = 5.0
    assert "(1 rejected on this topic)" in warned[0] and "50 rejected since the last warning, 51 in all" in warned[1]
    assert c.reject("/seg3/joint_commands", "x") is not None          # per topic
    assert inputs.merge_counts({"seg1": {"/a": 2, "/b": 0}, "seg3": {"/a": 1}}) == {"/a": 3}


def test_intruders_and_other_walks_from_the_graph():
    expected = {"/seg2/frames": "seg2", "/plan/trajectory": "planner"}
    pubs = {"/seg2/frames": [("/", "seg2"), ("/", "rogue")], "/plan/trajectory": [("/", "planner")],
            "/other": [("/", "x")]}
    assert inputs.find_intruders(pubs, expected) == [("/seg2/frames", "/rogue")]
    twin = {"/plan/trajectory": [("/", "planner"), ("/", "planner")]}
    assert inputs.find_intruders(twin, expected) == [("/plan/trajectory",
                                                      "/planner (a second publisher of that name)")]
    unnamed = {"/seg2/frames": [("/", "seg2"), ("_NODE_NAMESPACE_UNKNOWN_", inputs.UNKNOWN_NODE)]}
    assert inputs.find_intruders(unnamed, expected, unnamed_pending=["/seg2/frames"]) == []
    assert inputs.find_intruders(unnamed, expected) == [("/seg2/frames",
                                                         "_NODE_NAMESPACE_UNKNOWN_/" + inputs.UNKNOWN_NODE)]
    elsewhere = {"/seg2/frames": [("/run2", "seg2")]}
    assert inputs.find_intruders(elsewhere, expected) == [("/seg2/frames", "/run2/seg2")]
    nodes = [("fcp_walk", "/"), ("planner", "/"), ("planner", "/other_ns"), ("fcp_walk", "/")]
    assert inputs.other_walk_nodes(nodes, "/", ("planner", "fcp_walk", "sim_bridge"), {"fcp_walk": 1}) == \
        ["fcp_walk", "planner"]
    assert inputs.other_walk_nodes([("fcp_walk", "/")], "/", ("planner", "fcp_walk"), {"fcp_walk": 1}) == []


def test_rejections_message_round_trip_and_metrics():
    from fcp_bringup.analysis.metrics import compute_metrics
    from fcp_bringup.analysis.series import SeriesBuilder
    from fcp_common import names
    from fcp_common.ros import walk_msgs
    msg = walk_msgs.rejections_msg("seg1", {"/seg2/frames": 7})
    assert walk_msgs.rejections_from_msg(msg) == ("seg1", {"/seg2/frames": 7})
    b = SeriesBuilder()
    b.add(names.REJECTED_MESSAGES, walk_msgs.rejections_msg("seg1", {"/seg2/frames": 7}))
    b.add(names.REJECTED_MESSAGES, walk_msgs.rejections_msg("seg1", {"/seg2/frames": 3}))   # late, older
    b.add(names.REJECTED_MESSAGES, walk_msgs.rejections_msg("seg3", {"/seg2/frames": 5, "/seg4/gait": 0}))
    b.add(names.REJECTED_MESSAGES, walk_msgs.rejections_msg("sim_bridge", {}))
    m = compute_metrics(b.build(), {"segments": 3, "intruders": [{"topic": "/seg2/frames", "node": "/rogue"}]})
    assert m["rejected_messages"] == {"/seg2/frames": 12}
    assert m["intruders"] == [{"topic": "/seg2/frames", "node": "/rogue"}]
