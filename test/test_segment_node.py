"""fcp-segment as a process: a bad parameter, file or argument is one line naming it and exit 2, never a traceback;
--help lists every parameter. (Walks with real segments: test_walk.py, test_launcher.py.)"""
import subprocess

import pytest

from fcp_segment.node import PARAMS

OK = ["-p", "num_segments:=3", "-p", "u0:=[0.0, -0.4, -0.8]", "-p", "initial_cp:=[1, 2]", "-p", "use_sim_time:=true"]


def run(python, env, args, timeout=60):
    return subprocess.run([python, "-m", "fcp_segment.node"] + args, env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("extra,message", [
    (["-p", "robot_file:=/nonexistent"], "robot file /nonexistent: No such file or directory"),
    (["-p", "segment_index:=5"], "parameter segment_index = 5 is out of range: allowed 1 .. 3 (num_segments)"),
    (["-p", "segment_index:=0"], "parameter segment_index = 0 is out of range: allowed 1 .. 40"),
    (["-p", "u0:=[0.0, 1.0]"], "parameter u0 has 2 values: it needs num_segments = 3"),
    (["-p", "du:=-1.0"], "parameter du = -1.0 is out of range: allowed 0.0 .. 0.2"),
    (["-p", "intersegment:=floppy"], "parameter intersegment = 'floppy' is not allowed: allowed active | passive"),
    (["-p", "segment_idx:=2"], "unknown parameter(s) segment_idx"),
    (["-p", "checkpoint_dir:=/nonexistent/dir"],
     "parameter checkpoint_dir = '/nonexistent/dir': cannot write a checkpoint there (No such file or directory)"),
    (["-p", "tap_dir:=/nonexistent/dir"],
     "parameter tap_dir = '/nonexistent/dir': cannot write the tap file there (No such file or directory)"),
])
def test_bad_parameters_exit_2_naming_them(ros_env, python, extra, message):
    r = run(python, ros_env, ["--ros-args"] + OK + extra)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr


def test_bad_robot_file_contents(ros_env, python, tmp_path):
    bad = tmp_path / "robot.yaml"
    bad.write_text("segments: [\n")
    r = run(python, ros_env, ["--ros-args"] + OK + ["-p", f"robot_file:={bad}"])
    assert r.returncode == 2 and f"robot file {bad}: not valid YAML" in r.stderr and "Traceback" not in r.stderr
    bad.write_text("segments: 3\n")
    r = run(python, ros_env, ["--ros-args"] + OK + ["-p", f"robot_file:={bad}"])
    assert r.returncode == 2 and "missing key" in r.stderr and "Traceback" not in r.stderr


def test_stray_argument_and_help(ros_env, python):
    r = run(python, ros_env, ["stray"])
    assert r.returncode == 2 and "unknown argument(s) stray" in r.stderr
    h = run(python, ros_env, ["--help"])
    assert h.returncode == 0
    for p in PARAMS:
        assert p.name in h.stdout


def test_a_segment_with_three_parameters_takes_the_rest_from_the_planner(ros_env, python, spawn):
    """`fcp-segment --ros-args -p segment_index:=k -p num_segments:=S -p use_sim_time:=true` needs nothing else:
    u(s, 0), delta_u, u_end and its initial CPs come from the planner's latched topics."""
    from fcp_common.robot import load_robot
    from fcp_common.scenario import load_scenario
    from fcp_planner.plan import make_plan
    spawn([python, "-m", "fcp_planner.node", "--ros-args", "-p", "scenario:=flat_curve", "-p", "num_segments:=4"],
          env=ros_env)
    seg = spawn([python, "-m", "fcp_segment.node", "--ros-args", "-p", "segment_index:=3", "-p", "num_segments:=4",
                 "-p", "use_sim_time:=true"], env=ros_env)
    plan = make_plan(load_robot(segments=4), load_scenario("flat_curve"))
    line = ""
    for line in seg.stderr:
        if "plan received" in line:
            break
    else:
        raise AssertionError("the segment never received the plan")
    r, left = plan.initial_cp[2]
    assert f"u(s,0) = {plan.u0[2]:.3f} m, du = {plan.scenario.du} m/s, initial CPs R C_{r} L C_{left}" in line
    assert f"u_end {plan.scenario.u_end:.3f} m" in line and f"{len(plan.cps)} CPs" in line
