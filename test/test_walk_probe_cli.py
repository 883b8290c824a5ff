"""benchmarks/walk_probe_cli.py: the in-process walk probes' shared command line refuses bad input before the
walk, naming it."""
import pytest
from fixtures.benchmark_module import import_benchmark


@pytest.fixture(scope="module")
def cli():
    return import_benchmark("walk_probe_cli")


def test_good_input_gives_the_bridge_parameters(cli):
    a = cli.parser("probe").parse_args(["--segments", "5", "--duration", "3", "--bridge-param",
                                        "constraint_solver=dantzig"])
    assert (a.scenario, a.segments, a.duration, a.out) == ("flat_curve", 5, 3.0, None)
    assert cli.checked_bridge_params(a, "probe") == {"constraint_solver": "dantzig"}


@pytest.mark.parametrize("argv, message", [
    (["--duration", "0"], "probe: --duration 0.0: must be > 0 s"),
    (["--segments", "2"], "allowed 3 .. 40"),
    (["--scenario", "no_such_scene"], "no_such_scene"),
    (["--bridge-param", "foo=1"], "unknown bridge parameter foo"),
])
def test_bad_input_is_refused_naming_it(cli, capsys, argv, message):
    a = cli.parser("probe").parse_args(argv)
    assert cli.checked_bridge_params(a, "probe") is None
    assert message in capsys.readouterr().err


def test_write_json_makes_the_directory_and_nothing_without_out(cli, tmp_path):
    path = tmp_path / "a" / "b.json"
    cli.write_json(str(path), {"x": [1, 2]})
    assert path.read_text().replace(" ", "").replace("\n", "") == '{"x":[1,2]}'
    cli.write_json(None, {"x": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


def test_run_calls_the_probe_with_the_checked_input_or_refuses(cli, capsys):
    calls = []

    def probe(scenario, segments, duration, bridge_params=None):
        calls.append((scenario, segments, duration, bridge_params))
        return {"ok": True}
    a, out = cli.run(["--scenario", "straight", "--segments", "3"], "probe", "probe", probe)
    assert out == {"ok": True} and calls == [("straight", 3, None, {})]
    assert cli.run(["--segments", "41"], "probe", "probe", probe) is None
    assert len(calls) == 1 and "allowed 3 .. 40" in capsys.readouterr().err
