"""benchmarks/landing_chain.py: the split of a walk's landings and of the head's stance creep at the end of the
obstacle (`beyond`)."""
import types

import numpy as np
import pytest
from fixtures.benchmark_module import import_benchmark


@pytest.fixture(scope="module")
def landing_chain():
    return import_benchmark("landing_chain")


def test_landings_and_head_creep_split_at_the_obstacle_end(landing_chain):
    cp_pos = np.array([[1.0, 0, 0], [2.0, 0, 0], [3.9, 0, 0], [4.5, 0, 0]])
    ev = types.SimpleNamespace(touchdowns=[
        {"cp": 1, "error_m": 0.010}, {"cp": 2, "error_m": 0.030}, {"cp": 3, "error_m": 0.060},
        {"cp": 4, "error_m": 0.080}, {"cp": 4, "error_m": None}])
    creep = [(-0.02, 0.0, 0.0), (-0.03, 0.0, 0.0), (-0.05, 0.001, 0.0)]
    out = landing_chain.beyond(3.64, ev, cp_pos, creep, [0.5, 2.0, 4.1])
    assert out["end_x_m"] == 3.64
    assert out["before_and_on"]["landing"]["n"] == 2 and out["before_and_on"]["landing"]["mean_mm"] == 20.0
    assert out["beyond"]["landing"]["n"] == 2 and out["beyond"]["landing"]["mean_mm"] == 70.0
    assert out["before_and_on"]["head_creep_along_f_mean_mm"] == -25.0
    assert out["beyond"]["head_creep_along_f_mean_mm"] == -50.0


def test_no_stance_beyond_gives_none(landing_chain):
    ev = types.SimpleNamespace(touchdowns=[{"cp": 1, "error_m": 0.01}])
    out = landing_chain.beyond(3.0, ev, np.array([[1.0, 0, 0]]), [], [])
    assert out["beyond"]["landing"] is None and out["beyond"]["head_creep_along_f_mean_mm"] is None
