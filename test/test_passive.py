"""The passive baseline (ref. [6] of the paper): pure FCP posture of the bodies, and the passive joints' spring
and damper in the world and on fcp-walk's command line."""
import math
import subprocess
import sys

import numpy as np
import pytest

from fcp_common import names
from fcp_common.kinematics import leg_ik
from fcp_common.robot import load_robot
from fcp_common.transforms import rot_z
from fcp_segment.pure_fcp import pure_fcp_posture


@pytest.mark.parametrize("psi, theta", [(0.0, 0.0), (0.3, -0.2), (-1.0, 0.7)])
def test_pure_fcp_posture_is_the_tangent_frame_seen_from_the_cp_frame(psi, theta):
    """A CP frame yawed by psi and f heading theta (level): ^{B*}_C R = Rz(theta)^T Rz(psi) = Rz(psi - theta)."""
    R_c_g = rot_z(psi).T                                  # ^{C}_G R of a frame yawed by psi
    R = pure_fcp_posture(R_c_g, [math.cos(theta), math.sin(theta), 0.0])
    assert np.allclose(R, rot_z(psi - theta), atol=1e-12)


def test_pure_fcp_posture_pitches_with_the_slope_but_never_rolls():
    R = pure_fcp_posture(np.eye(3), [1.0, 0.0, 1.0])      # f climbing at 45 deg, CP frame = world
    ex, ey = R.T[:, 0], R.T[:, 1]                          # the desired body's axes in the CP (= world) frame
    assert np.allclose(ex, [math.sqrt(0.5), 0.0, math.sqrt(0.5)])
    assert ey[2] == pytest.approx(0.0, abs=1e-12)          # y horizontal: no roll


def _hanging_tail(k, c):
    """S = 3 standing, the tail's feet lifted 12 cm: the tail hangs from segment 2 through its passive pitch
    joint for 2 s. (seg3_pitch after 0.2 s and 2 s, its std over the last half second, bodies on the ground).
    The last half second: the feet's compliant pad damps the robot as well, and the undamped tail's ringing decays
    too (its std 1.36 mrad over the last second, 0.47 over the last half; the damped tail's 0.17 and 0.01: it is
    still settling in the first half of that second)."""
    from fcp_sim_bridge.world import World
    r = load_robot(segments=3)
    with World(r, 3, intersegment="passive", passive_stiffness=k, passive_damping=c) as w:
        cmd = {}
        for side, sg in (("R", -1.0), ("L", 1.0)):
            cmd.update(zip(names.leg_joint_names(3, side), leg_ik(r, side, np.array([0.0, sg * 0.3, -0.1])).q))
        w.apply_commands(cmd)
        q = []
        for _ in range(96):
            w.step_control_tick()
            q.append(w.joint_positions()["seg3_pitch"])
        return q[10], q[-1], float(np.std(q[72:])), w.body_ground_contacts()


def test_a_passive_spring_holds_the_hanging_tail_and_limp_joints_do_not():
    """Hand estimate: the tail (30.5 kg, centre 0.2 m behind the joint) pulls with m g l = 60 N m, so a spring of
    2000 N m/rad sags by about 0.03 rad; without a spring the tail folds down onto the ground."""
    sag_est = 30.5 * 9.81 * 0.2 / 2000.0
    _, q_end, _, ground = _hanging_tail(0.0, 0.0)
    assert abs(q_end) > 0.3 and 3 in ground                                    # limp: folded, tail down
    _, q_end, std_undamped, ground = _hanging_tail(2000.0, 0.0)
    assert 0.5 * sag_est < abs(q_end) < 1.5 * sag_est and not ground
    _, q_end, std_damped, _ = _hanging_tail(2000.0, 30.0)
    assert 0.5 * sag_est < abs(q_end) < 1.5 * sag_est
    assert std_damped < 0.1 * std_undamped                                     # the damper stops the ringing


def test_the_world_refuses_bad_spring_values():
    from fcp_sim_bridge.world import World
    r = load_robot(segments=3)
    for kw, msg in (({"passive_stiffness": -1.0}, "passive_stiffness = -1.0: allowed 0 .. 5000"),
                    ({"passive_damping": 51.0}, "passive_damping = 51.0: allowed 0 .. 50"),
                    ({"passive_stiffness": 10.0, "intersegment": "active"}, "intersegment='passive' only")):
        kw.setdefault("intersegment", "passive")
        with pytest.raises(ValueError, match=msg):
            World(r, 3, **kw)


@pytest.mark.parametrize("extra, msg", [
    (["--passive-stiffness", "10"], "--passive-stiffness goes with --intersegment passive"),
    (["--intersegment", "passive", "--passive-stiffness", "-1"], "--passive-stiffness -1 is out of range: allowed "
                                                                "0 .. 5000"),
    (["--intersegment", "passive", "--passive-damping", "60"], "--passive-damping 60 is out of range: allowed 0 .. 50"),
    (["--intersegment", "passive", "--passive-damping", "nan"], "--passive-damping nan is out of range")])
def test_fcp_walk_refuses_bad_spring_options_with_exit_2(tmp_path, extra, msg):
    p = subprocess.run([sys.executable, "-m", "fcp_bringup.launch.cli", "--segments", "3", "--scenario", "straight",
                        "--out", str(tmp_path / "o")] + extra, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert msg in p.stderr + p.stdout
    assert "Traceback" not in p.stderr


def test_the_passive_baseline_walks_its_first_second():
    """--intersegment passive (pure FCP, ref. [6]) runs: segment 2's joint command needed the levelled vertical that
    the pure-FCP posture does not compute, and every passive walk crashed at tick 0 (found re-running the baseline).
    The joints have no motor, so the segments command the angles they measure; the robot stays on its feet."""
    from fcp_bringup.inprocess import TwinWalk
    from fcp_common import names
    from fcp_planner.node import load_plan

    class Sink:
        def __init__(self):
            self.last = {}

        def publish(self, topic, msg):
            self.last[topic] = msg

    sink = Sink()
    tw = TwinWalk(load_plan("straight", 3), intersegment="passive", sink=sink)
    tw.start()
    try:
        for _ in range(48):
            tw.tick()
            for s in (2, 3):
                cmd = sink.last[names.joint_commands(s)]
                js = sink.last[names.joint_states(s)]
                for j in (f"seg{s}_yaw", f"seg{s}_pitch"):
                    assert cmd.position[list(cmd.name).index(j)] == js.position[list(js.name).index(j)], (s, j)
        assert tw.world.tick == 48 and tw.falls == 0
    finally:
        tw.close()
