"""TwinWalk's bridge_params: the bridge parameters a --params-file would give the distributed walk's bridge,
checked against the bridge's own table (the benchmarks' --bridge-param)."""
import pytest

from fcp_bringup.inprocess import TwinWalk
from fcp_bringup.launch.bridge_params import bridge_overrides, parse_bridge_params
from fcp_common.errors import ConfigError
from fcp_planner.node import load_plan


def test_items_are_read_as_yaml_values():
    assert parse_bridge_params(["constraint_solver=dantzig", "solver_iterations=150"]) == {
        "constraint_solver": "dantzig", "solver_iterations": 150}
    assert parse_bridge_params(None) == {}
    with pytest.raises(ConfigError, match="expected NAME=VALUE"):
        parse_bridge_params(["constraint_solver"])


@pytest.mark.parametrize("given, named", [
    ({"constraint_solver": "nope"}, r"allowed mlcp_pgs \| si \| dantzig"),
    ({"solver_iterations": 0}, "solver_iterations = 0 is out of range"),
    ({"solver_iterations": "many"}, "wrong type"),
    ({"no_such_parameter": 1}, "unknown bridge parameter no_such_parameter"),
    ({"duration": 3.0}, "duration is set by fcp-walk"),
    ({"num_segments": 5}, "num_segments is set by fcp-walk"),
])
def test_a_bad_or_managed_parameter_is_refused_by_name(given, named):
    with pytest.raises(ConfigError, match=named):
        bridge_overrides(given)


def test_the_twin_builds_its_world_with_them():
    plan = load_plan("straight", 3)
    default = TwinWalk(plan, duration=1.0)
    other = TwinWalk(plan, duration=1.0, bridge_params={"constraint_solver": "dantzig", "solver_iterations": 150})
    try:
        assert (default.world.constraint_solver, default.world.solver_iterations) == ("mlcp_pgs", 100)
        assert (other.world.constraint_solver, other.world.solver_iterations) == ("dantzig", 150)
    finally:
        default.close()
        other.close()
