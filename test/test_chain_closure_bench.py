"""benchmarks/chain_closure.py: the desired bodies' turns and tilts along a scenario's schedule, from the plan."""
import numpy as np
import pytest
from fixtures.benchmark_module import import_benchmark

from fcp_planner.node import load_plan


@pytest.fixture(scope="module")
def chain_closure():
    return import_benchmark("chain_closure")


def test_on_the_stairs_only_tilts_and_they_close_the_vertical_gaps(chain_closure):
    r = chain_closure.closure_at(load_plan("stairs", 10), 123.0)
    assert not any(r["turn_deg"]) and not any(r["gap_across_mm"])       # f is straight in plan view
    assert max(abs(g) for g in r["gap_vertical_mm"]) > 5.0               # measured 7.7 mm between tangent bodies
    tilts = np.radians(r["tilt_deg"])
    # tilting body k by v_k (nose up) moves its rear joint point down by v_k L / 2, the rear body's front one up:
    # what remains of each vertical gap is g - (v_k + v_{k+1}) L / 2
    left = np.array(r["gap_vertical_mm"]) - 1e3 * 0.5 * 0.40 * (tilts[:-1] + tilts[1:])
    assert np.abs(left).max() < 0.3 * max(abs(g) for g in r["gap_vertical_mm"])   # measured 1.2 of 7.7 mm (the weight)


def test_on_the_flat_lead_in_nothing_turns(chain_closure):
    r = chain_closure.closure_at(load_plan("flat_curve", 5), 0.0)
    assert not any(r["turn_deg"]) and not any(r["tilt_deg"])


def test_a_negative_time_is_refused(chain_closure, capsys):
    assert chain_closure.main(["--at", "-1"]) == 2
    assert "--at" in capsys.readouterr().err
