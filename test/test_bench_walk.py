"""benchmarks/bench_walk.py: the runs it makes of each setting (one per perception seed) and the spread it reports
over them."""
import argparse
import os

import pytest
from fixtures.benchmark_module import import_benchmark


@pytest.fixture(scope="module")
def bench_walk():
    return import_benchmark("bench_walk")


def test_one_run_per_seed_with_the_seed_and_the_noise(bench_walk):
    a = argparse.Namespace(runs=["stairs:passive:500:10", "flat_curve:active"], seeds=[3, 4], out="o",
                           segments=10, perception_noise=1e-4, video=False, inprocess=True, bridge_param=[])
    jobs = bench_walk.jobs_of(a)
    assert [(n, spec, d) for n, spec, d, _ in jobs] == [
        ("stairs:passive:500:10@seed3", "stairs:passive:500:10", os.path.join("o", "stairs_passive_500_10_seed3")),
        ("stairs:passive:500:10@seed4", "stairs:passive:500:10", os.path.join("o", "stairs_passive_500_10_seed4")),
        ("flat_curve:active@seed3", "flat_curve:active", os.path.join("o", "flat_curve_active_seed3")),
        ("flat_curve:active@seed4", "flat_curve:active", os.path.join("o", "flat_curve_active_seed4"))]
    argv = jobs[1][3]
    assert argv[argv.index("--perception-seed") + 1] == "4"
    assert float(argv[argv.index("--perception-noise") + 1]) == 1e-4
    assert argv[argv.index("--passive-stiffness") + 1] == "500" and "--inprocess" in argv


def test_without_seeds_one_run_as_before(bench_walk):
    a = argparse.Namespace(runs=["stairs_faces:active"], seeds=None, out="o", segments=10, perception_noise=0.0,
                           video=True, inprocess=False, bridge_param=[])
    (name, spec, d, argv), = bench_walk.jobs_of(a)
    assert (name, spec, d) == ("stairs_faces:active", "stairs_faces:active", os.path.join("o", "stairs_faces_active"))
    assert "--perception-seed" not in argv and "--perception-noise" not in argv and "--no-video" not in argv
    assert "--bridge-param" not in argv


def test_bridge_params_go_to_every_run(bench_walk):
    a = bench_walk.parse_args(["--runs", "flat_curve:active", "stairs:active", "--bridge-param",
                                "constraint_solver=dantzig", "--bridge-param", "solver_iterations=150"])
    for _, _, _, argv in bench_walk.jobs_of(a):
        i = argv.index("--bridge-param")
        assert argv[i:i + 4] == ["--bridge-param", "constraint_solver=dantzig", "--bridge-param",
                                 "solver_iterations=150"]


def test_the_spread_is_min_median_max_and_counts(bench_walk):
    runs = [{"completed": True, "within_floors": True, "within_goals": False, "cp_landing_error_mean_m": v,
             "steps_on_faces": n} for v, n in ((0.03, 40), (0.06, 27), (0.02, 30))]
    runs.append({"completed": False, "within_floors": False, "within_goals": False, "cp_landing_error_mean_m": None,
                 "steps_on_faces": 5})
    s = bench_walk.spread(runs)
    assert (s["runs"], s["completed"], s["within_floors"], s["within_goals"]) == (4, 3, 3, 0)
    assert s["cp_landing_error_mean_m"] == {"min": 0.02, "median": 0.03, "max": 0.06}
    assert s["steps_on_faces"] == {"min": 5, "median": 28.5, "max": 40}
    assert "stance_slip_max_m" not in s
