"""Accuracy sweep where nobody tuned the controller: tighter bends, other S, faster delta_u, perception noise.

    .venv/bin/python benchmarks/bench_sweep.py --out runs/bench_sweep [--runner inprocess|walk] [--cases NAME ...]
    .venv/bin/python benchmarks/bench_sweep.py --out runs/bench_sweep --list

Each case is a scenario (a shipped one, or one this script writes into OUT/scenarios/ from the flat_curve pattern),
a number of segments S, and optionally a delta_u and a perception noise sigma. The runner:

- `inprocess` (default): `fcp-walk --inprocess`, the distributed run's exact twin in one process (the same
  ground truth bit for bit, test/test_inprocess.py), with fcp-walk's own end conditions and metrics.
- `walk`: fcp-walk (S + 2 processes, lockstep, recorded), as benchmarks/bench_walk.py.

Writes OUT/CASE/metrics.json per case and OUT/bench_sweep.json (every case's summary against the floors, which
runner produced it, and where the planner's FCP-wave bound on delta_u applied), and prints a table.
Floors (the issue's): mean position error 5 % of the pitch, max 15 %, mean orientation error 5 deg, head tilt max
3 deg, CP landing error mean 2 cm.
"""
import argparse
import json
import os
import subprocess
import sys
import time
import warnings

import yaml

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from fcp_common.robot import load_robot  # noqa: E402

FLOORS = {"position_error_mean_frac": 0.05, "position_error_max_frac": 0.15, "orientation_error_mean_deg": 5.0,
          "head_tilt_max_deg": 3.0, "cp_landing_error_mean_m": 0.02}


def bend_scenario(radius: float, name: str) -> dict:
    """An S-curve of two opposite bends of `radius` [m] (60 deg left, 45 deg right, clothoid transitions of
    0.5 m as in flat_curve), f ending 0.1 m before the path does."""
    from fcp_common.trajectory import curvature_profile
    path = [{"straight": 0.4}, {"arc": {"radius": radius, "angle_deg": 60, "transition": 0.5}}, {"straight": 0.3},
            {"arc": {"radius": radius, "angle_deg": -45, "transition": 0.5}}]
    length, _ = curvature_profile(path, 0.01)
    return {"name": name, "description": f"S-curve, both bends of radius {radius} m (bench_sweep)",
            "terrain": {"type": "flat"}, "path": path, "u_end": round(float(length) - 0.1, 3), "du": 0.03,
            "head_u0": 0.0}


def cases(L: float) -> dict:
    """{case name: (scenario name or dict, S, delta_u or None, perception noise sigma)}"""
    c = {}
    for k in (2.5, 3.0):
        r = round(k * L, 4)
        name = f"bend_r{k:g}L"
        for S in (5, 10):
            c[f"{name}_S{S}"] = (bend_scenario(r, name), S, None, 0.0)
    for S in (3, 5, 8, 12):
        c[f"flat_curve_S{S}"] = ("flat_curve", S, None, 0.0)
    for S in (5, 10):
        c[f"flat_curve_du0.04_S{S}"] = ("flat_curve", S, 0.04, 0.0)
    c["flat_curve_noise5mm_S10"] = ("flat_curve", 10, None, 0.005)
    return c


def scenario_file(spec, du, out: str, case: str) -> str:
    """A scenario path: the shipped one, or a YAML written into OUT/scenarios/ (with delta_u overridden)."""
    from fcp_common import paths
    if isinstance(spec, str):
        if du is None:
            return spec
        with open(paths.scenario_yaml(spec)) as f:
            spec = yaml.safe_load(f)
    spec = dict(spec)
    if du is not None:
        spec["du"] = du
        spec["name"] = f"{spec['name']}_du{du:g}"
    d = os.path.join(out, "scenarios")
    os.makedirs(d, exist_ok=True)
    p = os.path.join(d, f"{case}.yaml")
    with open(p, "w") as f:
        yaml.safe_dump(spec, f, sort_keys=False)
    return p


# --- the runners ------------------------------------------------------------------------------------------------
def planned_du(scenario: str, S: int):
    """(delta_u [m/s] the planner walks, [its FCP-wave warnings]) for the scenario at S segments."""
    from fcp_common.scenario import load_scenario
    from fcp_planner.plan import make_plan
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan = make_plan(load_robot(segments=S), load_scenario(scenario))
    return float(plan.scenario.du), [str(w.message) for w in caught if "FCP wave" in str(w.message)]


def run_case(runner: str, scenario: str, S: int, sigma: float, out_dir: str, duration: float = None) -> dict:
    """One fcp-walk run: `inprocess` is `fcp-walk --inprocess` (the distributed run's exact twin in one process),
    `walk` the distributed graph (S + 2 processes, lockstep, recorded). Returns its metrics.json with the runner
    and the planned delta_u added, or {"error": ...}."""
    walk = os.path.join(os.path.dirname(sys.executable), "fcp-walk")
    cmd = [walk, "--segments", str(S), "--scenario", scenario, "--out", out_dir, "--overwrite", "--no-video",
           "--perception-noise", str(sigma)]
    if runner == "inprocess":
        cmd.append("--inprocess")
    if duration is not None:
        cmd += ["--duration", str(duration)]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    path = os.path.join(out_dir, "metrics.json")
    if not os.path.isfile(path):
        return {"error": f"fcp-walk exit {p.returncode}: {p.stderr[-400:]}"}
    with open(path) as f:
        m = json.load(f)
    m["runner"] = runner
    m["du"], m["du_capped"] = planned_du(scenario, S)
    return m


# --- the report -------------------------------------------------------------------------------------------------
def summarise(m: dict) -> dict:
    """The worst segment of each measure, and whether the run is inside the floors."""
    from fcp_bringup.analysis.metrics import worst_segments
    L = m["segment_pitch_m"]
    seg = [e for e in m["per_segment"].values() if e["position_error_mean_m"] is not None]
    out = {"runner": m.get("runner"), "segments": m["segments"], "du": m.get("du"), "du_capped": bool(m.get(
        "du_capped")), "completed": m["completed"], "reason": m["reason"], "falls": m["falls"],
        "real_time_factor": m["real_time_factor"]}
    if seg:
        w = worst_segments(m)
        out.update({
            "position_error_mean_frac": max(e["position_error_mean_m"] for e in seg) / L,
            "position_error_max_frac": max(e["position_error_max_m"] for e in seg) / L,
            "orientation_error_mean_deg": max(e["orientation_error_mean_deg"] for e in seg),
            "head_tilt_max_deg": m["per_segment"]["1"]["tilt_max_deg"],
            "tilt_max_deg": w["tilt_max_deg"][1] if w["tilt_max_deg"] else None,
            "lag_max_m": w["lag_max_m"][1] if w["lag_max_m"] else None,
            "cp_landing_error_mean_m": m["feet"]["cp_landing_error_mean_m"],
            "cp_landing_error_max_m": m["feet"]["cp_landing_error_max_m"],
            "stance_slip_max_m": m["feet"]["stance_slip_max_m"]})
    out["within_floors"] = bool(m["completed"] and m["falls"] == 0 and seg and all(
        out.get(k) is not None and out[k] <= v for k, v in FLOORS.items()))
    return out


def table(report: dict) -> str:
    rows = ["| case | runner | S | δu [m/s] | completed | falls | pos. mean | pos. max | orient. mean | head tilt "
            "max | tilt max (worst seg.) | lag max | landing mean / max | slip max | floors |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in report["cases"].items():
        s = r.get("summary")
        if s is None:
            rows.append(f"| {name} | – | – | – | error: {r.get('error', '')[:60]} |" + " – |" * 10)
            continue

        def pct(k, s=s):
            return f"{100 * s[k]:.1f} %" if s.get(k) is not None else "–"

        def num(k, scale=1.0, fmt="{:.2f}", unit="", s=s):
            return (fmt.format(s[k] * scale) + unit) if s.get(k) is not None else "–"
        done = "yes" if s["completed"] else f"no: {s['reason'][:120]}"
        du = f"{s['du']:.4g}" + (" (capped)" if s["du_capped"] else "") if s.get("du") else "–"
        rows.append(f"| {name} | {s['runner']} | {s['segments']} | {du} | {done} | {s['falls']} | "
                    f"{pct('position_error_mean_frac')} | {pct('position_error_max_frac')} | "
                    f"{num('orientation_error_mean_deg', unit='°')} | {num('head_tilt_max_deg', unit='°')} | "
                    f"{num('tilt_max_deg', unit='°')} | {num('lag_max_m', 1000, '{:.0f}', ' mm')} | "
                    f"{num('cp_landing_error_mean_m', 1000, '{:.1f}')} / "
                    f"{num('cp_landing_error_max_m', 1000, '{:.1f}', ' mm')} | "
                    f"{num('stance_slip_max_m', 1000, '{:.1f}', ' mm')} | "
                    f"{'inside' if s['within_floors'] else 'outside'} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/bench_sweep")
    ap.add_argument("--runner", choices=("inprocess", "walk"), default="inprocess")
    ap.add_argument("--cases", nargs="*", help="case names (default: all; --list shows them)")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--duration", type=float, help="stop each walk after this much sim time (a smoke test)")
    ap.add_argument("--from-existing", action="store_true", help="only collect OUT/CASE/metrics.json (made by "
                    "--runner)")
    a = ap.parse_args(argv)
    L = load_robot().segment_pitch
    all_cases = cases(L)
    if a.list:
        for n, (scn, S, du, sig) in all_cases.items():
            print(f"{n}: scenario {scn if isinstance(scn, str) else scn['name']}, S = {S}, du {du or 'scenario'}, "
                  f"noise {sig}")
        return 0
    chosen = a.cases or list(all_cases)
    bad = [c for c in chosen if c not in all_cases]
    if bad:
        print(f"bench_sweep: unknown cases {bad}; allowed: {', '.join(all_cases)}", file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "bench_sweep.json")
    report = {"floors": FLOORS, "segment_pitch_m": L, "cases": {}}
    if os.path.isfile(path):
        with open(path) as f:
            report["cases"].update(json.load(f).get("cases", {}))
    for name in chosen:
        scn, S, du, sig = all_cases[name]
        d = os.path.join(a.out, name)
        if a.from_existing:
            if not os.path.isfile(os.path.join(d, "metrics.json")):
                continue
            with open(os.path.join(d, "metrics.json")) as f:
                m = json.load(f)
            # what run_case adds: the runner (the runs are taken as made by --runner) and the planned delta_u
            m["runner"] = a.runner
            m["du"], m["du_capped"] = planned_du(scenario_file(scn, du, a.out, name), S)
        else:
            t0 = time.monotonic()
            print(f"{name}: {a.runner} ...", file=sys.stderr, flush=True)
            f = scenario_file(scn, du, a.out, name)
            m = run_case(a.runner, f, S, sig, d, a.duration)
            print(f"{name}: {time.monotonic() - t0:.0f} s wall", file=sys.stderr, flush=True)
        if "error" in m:
            report["cases"][name] = {"error": m["error"]}
        else:
            report["cases"][name] = {"scenario": m["scenario"], "perception_noise_m": sig,
                                     "summary": summarise(m), "du_capped": m.get("du_capped")}
        with open(path, "w") as f:
            json.dump(report, f, indent=1)
        print(name, json.dumps(report["cases"][name].get("summary", report["cases"][name])), flush=True)
    print(table(report))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
