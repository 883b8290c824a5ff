"""fcp_common.ros.exit_guard: a process past its deadline ends with the code given, even stuck in C code that
holds the GIL (where a hung DDS teardown is); one that ends before it keeps its own code."""
import subprocess
import sys

import pytest

from fcp_common.ros import exit_guard

# a regular expression that backtracks for minutes inside the C matcher, which holds the GIL all along
STUCK_IN_C = "import re; re.match(r'(a+)+$', 'a' * 40 + 'b')"


def _run(code: str):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)


def test_a_process_stuck_holding_the_gil_ends_with_the_armed_code():
    p = _run("from fcp_common.ros import exit_guard\n"
             "assert exit_guard.arm(1.5, 7)\n" + STUCK_IN_C + "\nprint('finished')")
    assert p.returncode == 7, p.stderr
    assert "finished" not in p.stdout
    assert "in match" in p.stderr          # faulthandler's dump of the stuck thread, before the end


def test_a_process_that_ends_in_time_keeps_its_own_code_and_says_nothing():
    p = _run("import sys\nfrom fcp_common.ros import exit_guard\n"
             "assert exit_guard.arm(600.0, 7)\nprint('finished')\nsys.exit(3)")
    assert (p.returncode, p.stdout, p.stderr) == (3, "finished\n", "")


@pytest.mark.parametrize("seconds, code", [(0.0, 0), (-1.0, 0), (1.0, 256), (1.0, -1)])
def test_bad_arguments_are_refused(seconds, code):
    with pytest.raises(ValueError, match="seconds must be > 0 and code 0 .. 255"):
        exit_guard.arm(seconds, code)


def test_close_rclpy_ends_a_teardown_stuck_holding_the_gil_with_the_run_code():
    # node_main.close_rclpy, the last step of fcp-walk, fcp-record, fcp-replay and the node executables: a closer
    # stuck in C (as a hung DDS participant destruction) cannot keep the process past the deadline
    p = _run("import rclpy\nfrom fcp_common.ros import node_main\nnode_main.TEARDOWN_TIMEOUT_S = 1.5\n"
             "rclpy.init()\n"
             "def stuck():\n    " + STUCK_IN_C + "\n"
             "node_main.close_rclpy(4, stuck)\nprint('finished')")
    assert p.returncode == 4, p.stderr
    assert "finished" not in p.stdout


def test_close_rclpy_runs_every_closer_and_shuts_rclpy_down_though_one_raises():
    p = _run("import sys, rclpy\nfrom fcp_common.ros import node_main\nrclpy.init()\ncalls = []\n"
             "def bad():\n    raise RuntimeError('boom')\n"
             "node_main.close_rclpy(0, bad, None, lambda: calls.append('second'))\n"
             "print(calls, rclpy.ok())\nsys.exit(3)")
    assert p.returncode == 3, p.stderr
    assert p.stdout == "['second'] False\n"
    assert "boom" in p.stderr


def test_a_start_up_stuck_holding_the_gil_ends_with_the_code_given():
    # node_main.startup_deadline, around rclpy.init and node creation in every executable: a DDS start-up stuck in
    # C (as a Fast DDS shared-memory port locked by a killed process) cannot hang the process
    p = _run("from fcp_common.ros import node_main\nnode_main.STARTUP_TIMEOUT_S = 1.5\n"
             "with node_main.startup_deadline(5):\n    " + STUCK_IN_C + "\nprint('finished')")
    assert p.returncode == 5, p.stderr
    assert "finished" not in p.stdout
    assert "in match" in p.stderr


def test_a_start_up_that_ends_in_time_takes_its_deadline_back():
    # past the block, the process lives on beyond the start-up deadline and ends with its own code, silently
    # (5 s: the stack dump, due a second before the deadline, must not fire on a busy machine between arm and
    # disarm; the process then lives 2 s past the deadline)
    p = _run("import sys, time\nfrom fcp_common.ros import node_main\nnode_main.STARTUP_TIMEOUT_S = 5.0\n"
             "with node_main.startup_deadline(5):\n    pass\n"
             "time.sleep(7.0)\nprint('finished')\nsys.exit(3)")
    assert (p.returncode, p.stdout, p.stderr) == (3, "finished\n", "")


def test_a_start_up_that_raises_takes_its_deadline_back_too():
    p = _run("import sys, time\nfrom fcp_common.ros import node_main\nnode_main.STARTUP_TIMEOUT_S = 5.0\n"
             "try:\n    with node_main.startup_deadline(5):\n        raise KeyError('x')\n"
             "except KeyError:\n    pass\ntime.sleep(7.0)\nsys.exit(3)")
    assert (p.returncode, p.stderr) == (3, "")
