"""Every bad input is a clear exit 2 (issue 12, part 5): scenario and robot files with bounds on every number
(pure loading), and fcp-walk refusing them before any process starts."""
import os
import subprocess
import sys
import time

import pytest
import yaml

from fcp_common import paths
from fcp_common.errors import ConfigError
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario

FCP_WALK = os.path.join(os.path.dirname(sys.executable), "fcp-walk")
STRAIGHT = {"name": "t", "terrain": {"type": "flat"}, "path": [{"straight": 1.2}], "u_end": 1.2, "du": 0.04,
            "head_u0": 0.0}
ARC = {"arc": {"radius": 1.0, "angle_deg": 30.0}}


def _write(tmp_path, data, text=None):
    p = tmp_path / "s.yaml"
    p.write_text(text if text is not None else yaml.safe_dump(data))
    return str(p)


@pytest.mark.parametrize("change, key", [
    ({"du": "abc"}, "du = 'abc' is not a number"),
    ({"du": float("nan")}, "du = nan is out of range"),
    ({"u_end": float("inf")}, "u_end = inf is out of range"),
    ({"head_u0": float("nan")}, "head_u0 = nan is out of range"),
    ({"head_u0": [1]}, "head_u0 = \\[1\\] is not a number"),
    ({"max_sim_time": -5}, "max_sim_time = -5 is out of range"),
    ({"max_sim_time": 0}, "max_sim_time = 0 is out of range"),
    ({"cp_lateral": 0}, "cp_lateral"),
    ({"path": [{"arc": {"radius": 0, "angle_deg": 90}}]}, "path\\[0\\].arc.radius = 0 is out of range"),
    ({"path": [{"spiral": 3}]}, "path\\[0\\] = {'spiral': 3} is not a path piece"),
    ({"path": [{"straight": 1.2, "arc": {}}]}, "is not a path piece"),
    ({"path": [{"arc": {"radius": 1.0}}]}, "needs radius and angle_deg"),
    ({"path": [{"arc": {"radius": 1.0, "angle_deg": 1e9}}]}, "angle_deg = 1000000000.0 is out of range"),
    ({"path": [{"arc": {"radius": 1e4, "angle_deg": 700}}]}, "longer than 1000 m"),
    ({"path": [{"straight": 600}, {"straight": 600}]}, "longer than 1000 m \\(at path\\[1\\]\\)"),
    ({"path": [{"arc": {"radius": 1.0, "angle_deg": 10, "transition": 1.0}}]}, "shorter than its transition"),
    ({"path": [{"straight": 900}], "trajectory_spacing": 0.001}, "samples; allowed at most"),
    ({"contact_points": [[0.0, float("nan")]]}, "contact_points\\[0\\] = nan"),
    ({"contact_points": [[0.0, 0.3]] * 5001}, "5001 contact_points; allowed at most 5000"),
    ({"segments": 2.5}, "segments"),
    ({"terrain": {"type": "stairs", "rise": "abc"}}, "terrain.rise = 'abc'"),
    ({"terrain": {"type": "stairs", "rise": 0.05, "steps_up": 1e9}}, "terrain.steps_up"),
    ({"terrain": "stairs"}, "expected a mapping"),
])
def test_scenario_numbers_are_bounded_with_a_message_naming_the_key(tmp_path, change, key):
    t0 = time.process_time()
    with pytest.raises(ConfigError, match=key):
        load_scenario(_write(tmp_path, {**STRAIGHT, **change}))
    assert time.process_time() - t0 < 60          # CPU, not wall: refused without building anything big


def test_a_yaml_1e9_string_is_read_as_a_number_and_bounded(tmp_path):
    text = yaml.safe_dump({**STRAIGHT, "path": [ARC]}).replace("30.0", "1e9")
    with pytest.raises(ConfigError, match="angle_deg = '1e9' is out of range \\[-720, 720\\] deg"):
        load_scenario(_write(tmp_path, None, text))


def test_good_scenarios_still_load():
    for name in paths.scenario_names():
        assert load_scenario(name).du > 0


@pytest.mark.parametrize("edit, key", [
    (lambda y: y["leg"].update(femur=float("nan")), "leg.femur = nan must be > 0"),
    (lambda y: y["leg"].update(femur=float("inf")), "leg.femur"),
    (lambda y: y["body"].update(length="abc"), "wrong type or form"),
    (lambda y: y["leg"].update(hip_y=float("nan")), "leg.hip_y = nan is not a finite number"),
    (lambda y: y["gait"].update(p_up=[0.08, float("inf"), -0.1]), "gait.p_up\\[1\\] = inf"),
])
def test_robot_numbers_are_finite(tmp_path, edit, key):
    with open(paths.robot_yaml()) as f:
        y = yaml.safe_load(f)
    edit(y)
    p = tmp_path / "robot.yaml"
    p.write_text(yaml.safe_dump(y))
    with pytest.raises(ConfigError, match=key):
        load_robot(str(p))


def test_fcp_walk_refuses_a_bad_scenario_before_starting_anything(ros_env, tmp_path):
    """max_sim_time: -5 (and the others above) are exit 2 with the message; no process, no --out."""
    path = _write(tmp_path, {**STRAIGHT, "max_sim_time": -5})
    out = tmp_path / "out"
    p = subprocess.run([FCP_WALK, "--segments", "3", "--scenario", path, "--out", str(out)], env=ros_env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "max_sim_time = -5 is out of range" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not out.exists()
