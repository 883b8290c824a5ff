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
