"""benchmarks/cp_echo.py: at every touch-down, where the foot landed against the forward foot and the plan, and the
commanded jump of eq. 18; and its statistics of how alike the jumps of followers on one CP are."""
import numpy as np
import pytest
from fixtures.benchmark_module import import_benchmark
from fixtures.planar import LONG_CLOTHOID, planar_f


@pytest.fixture(scope="module")
def cp_echo():
    return import_benchmark("cp_echo")


def test_followers_land_where_the_forward_foot_stood(cp_echo):
    # S = 3 on flat_curve's straight lead-in: every segment touches down several times
    out = cp_echo.probe("flat_curve", 3, 30.0)
    per = out["per_segment"]
    assert out["touchdowns"] >= 12
    for s in ("1", "2", "3"):
        assert per[s]["jump_mm"]["n"] >= 4
        # the tread of a CP is where the forward foot stood, to well under a millimetre on the straight
        assert per[s]["landing_vs_forward_mm"]["max"] < 1.0, per[s]
        assert 0.0 <= per[s]["landing_vs_plan_mm"]["mean"] <= per[s]["landing_vs_plan_mm"]["max"]
    for r in out["rows"]:
        assert r["segment"] in (1, 2, 3) and r["side"] in ("R", "L") and len(r["jump_mm"]) == 2
        if r["segment"] == 1:       # the head's forward "foot" is the plan's CP
            assert r["landing_vs_forward_mm"] == r["landing_vs_plan_mm"]


def _row(s, cp, jump, side="R"):
    return {"segment": s, "side": side, "cp": cp, "tick": 0, "landing_vs_forward_mm": 0.1,
            "landing_vs_plan_mm": 1.0, "jump_mm": list(jump)}


def test_summarise_finds_a_jump_that_belongs_to_the_cp(cp_echo):
    # segments 2 .. 9 on C_5 all sent by (6, 8) mm give one CP with mean 10 mm and no spread, and cosine 1
    rows = [_row(s, 5, (6.0, 8.0)) for s in range(2, 10)]
    out = cp_echo.summarise(rows, 9)
    assert out["echo"]["pairs"] == 7 and out["echo"]["pairs_both_over_min"] == 7
    assert out["echo"]["cosine_median"] == pytest.approx(1.0)
    assert out["echo"]["difference_mean_mm"] == pytest.approx(0.0)
    assert out["per_cp"]["n"] == 1
    c = out["per_cp"]["largest"][0]
    assert (c["cp"], c["followers"]) == (5, 7)
    assert c["mean_jump_mm"] == pytest.approx(10.0) and c["spread_mm"] == pytest.approx(0.0)


def test_summarise_tells_jumps_of_the_segments_apart(cp_echo):
    # alternating directions: cosine -1, the difference twice the size, the per-CP mean cancels to 0
    rows = [_row(s, 7, (5.0, 0.0) if s % 2 else (-5.0, 0.0)) for s in range(3, 11)]
    out = cp_echo.summarise(rows, 10)
    assert out["echo"]["cosine_median"] == pytest.approx(-1.0)
    assert out["echo"]["difference_mean_mm"] == pytest.approx(10.0)
    c = out["per_cp"]["largest"][0]
    assert c["mean_jump_mm"] == pytest.approx(0.0, abs=1e-9) and c["spread_mm"] == pytest.approx(5.0)
    assert np.isclose(out["per_segment"]["3"]["jump_mm"]["mean"], 5.0)


def test_summarise_ties_the_jumps_across_to_kappa_prime(cp_echo):
    # followers sent across against kappa' (3 mm per 1/m^2) on the clothoids, 1 mm along f elsewhere
    rows = []
    for s in range(3, 9):
        for j, kp in enumerate((0.0, 1.6, -1.6, 0.0, 0.8)):
            r = _row(s, 10 + j, (1.0, 0.0) if kp == 0.0 else (0.0, -3.0 * kp))
            r["kappa_prime"] = kp
            rows.append(r)
    c = cp_echo.summarise(rows, 8)["curvature"]
    assert c["followers"] == 30
    assert c["corr_jump_across_kappa_prime"] == pytest.approx(-1.0, abs=1e-3)
    assert c["where_changing"]["n"] == 18 and c["elsewhere"]["n"] == 12
    assert c["where_changing"]["jump_mean_mm"] == pytest.approx(3.0 * (1.6 + 1.6 + 0.8) / 3, abs=1e-3)
    assert c["elsewhere"]["jump_mean_mm"] == pytest.approx(1.0)


def test_kappa_prime_of_a_clothoid(cp_echo):
    f = planar_f(LONG_CLOTHOID)                    # kappa' = 1 / (1.2 * 1.6) on 1.0 .. 2.6 m
    assert cp_echo.kappa_prime(f, 1.8, 0.4) == pytest.approx(1.0 / (1.2 * 1.6), rel=0.02)
    assert cp_echo.kappa_prime(f, 0.4, 0.4) == pytest.approx(0.0, abs=1e-6)
