"""benchmarks/chain_lag.py: a foot's offset from its CP along and across f, and the head's stance jumps."""
import math

import numpy as np
import pytest
from fixtures.benchmark_module import import_benchmark

from fcp_common.trajectory import Trajectory


@pytest.fixture(scope="module")
def chain_lag():
    return import_benchmark("chain_lag")


def _diagonal_f():
    """f: the straight line y = x on z = 0, 2 m long (tangent (1, 1, 0)/sqrt 2)."""
    u = np.linspace(0.0, 2.0, 21)
    pos = np.stack([u / math.sqrt(2), u / math.sqrt(2), np.zeros_like(u)], axis=1)
    tan = np.tile([1 / math.sqrt(2), 1 / math.sqrt(2), 0.0], (len(u), 1))
    return Trajectory(2.0, pos, tan)


def test_offset_is_measured_along_and_across_the_tangent_at_the_cp(chain_lag):
    f = _diagonal_f()
    cp = np.array([0.5, 0.5, 0.0])
    # 3 cm behind the CP along f, 1 cm to its left, 2 cm above it (height does not count)
    foot = cp + 0.03 * np.array([-1, -1, 0]) / math.sqrt(2) + 0.01 * np.array([-1, 1, 0]) / math.sqrt(2) + [0, 0, 0.02]
    along, across = chain_lag.offset_from_cp(f, foot, cp)
    assert along == pytest.approx(-0.03, abs=1e-9)
    assert across == pytest.approx(0.01, abs=1e-9)


def _s(t, side, cp, along, spring=True):
    return {"t": t, "side": side, "cp": cp, "along": along, "spring": spring}


def test_a_jump_is_the_first_large_change_of_one_leg_on_one_cp(chain_lag):
    samples = [_s(0.0, "L", 7, 0.000), _s(0.0, "R", 8, 0.000),
               _s(0.5, "L", 7, -0.001), _s(0.5, "R", 8, -0.010),      # R: 10 mm, below the 20 mm threshold
               _s(1.0, "L", 7, -0.066, spring=False), _s(1.0, "R", 8, -0.012),
               _s(1.5, "L", 7, -0.100, spring=False),                 # the same stance again: not counted twice
               _s(2.0, "L", 9, 0.000), _s(4.0, "L", 9, -0.05)]        # 2 s apart: beyond the 1 s window
    found = chain_lag.jumps(samples, 0.02)
    assert len(found) == 1
    j = found[0]
    assert (j["side"], j["cp"], j["t"]) == ("L", 7, 1.0)
    assert j["from"] == -0.001 and j["to"] == -0.066
    assert j["spring_before"] is True and j["spring_after"] is False


def test_bad_sample_period_exits_2(chain_lag, capsys):
    assert chain_lag.main(["--every", "0"]) == 2
    assert "--every" in capsys.readouterr().err


@pytest.mark.parametrize("args, named", [(["--segments", "1"], "allowed 3 .. 40"), (["--scenario", "nope"], "nope")])
def test_bad_walk_exits_2_naming_it(chain_lag, capsys, args, named):
    assert chain_lag.main(args) == 2
    assert named in capsys.readouterr().err
