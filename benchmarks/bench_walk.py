"""Walk benchmark: runs fcp-walk (S = 10, lockstep, real processes) on the paper's scenarios and writes one JSON
with the metrics of each run and the issue's floors and goals, so the README's result table comes from one command:

    .venv/bin/python benchmarks/bench_walk.py --out runs/bench_walk [--segments 10] [--runs flat_curve:active ...]
        [--inprocess] [--perception-noise SIGMA_M] [--seeds N ...] [--jobs J] [--bridge-param NAME=VALUE ...]

--inprocess runs each walk as `fcp-walk --inprocess`, the distributed run's exact twin in one process (same ground
truth bit for bit, test/test_inprocess.py): one core instead of S + 2 processes. --seeds runs every setting once
per perception seed (with --perception-noise, another draw of the noise each) and reports each measure's min /
median / max over them: how far a setting's figures spread, which one run cannot tell.

A run is SCENARIO:MODE or SCENARIO:passive:K:C (the passive joints' spring K [N m/rad] and damper C [N m s/rad],
fcp-walk --passive-stiffness/--passive-damping). Each run leaves its own DIR (walk.mcap, metrics.json, errors.png,
path.png) under --out, and fcp-walk's output in DIR.log; --from-existing recomputes nothing and only collects the
metrics.json files there.
"""
import argparse
import concurrent.futures
import json
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from fcp_bringup.analysis.metrics import worst_segments  # noqa: E402

# the floors and the goals of the accuracy issue (stairs: twice these)
FLOORS = {"position_error_mean_frac": 0.05, "position_error_max_frac": 0.15, "orientation_error_mean_deg": 5.0,
          "head_tilt_max_deg": 3.0, "cp_landing_error_mean_m": 0.02}
GOALS = {"position_error_mean_frac": 0.03, "position_error_max_frac": 0.10, "orientation_error_mean_deg": 3.0,
         "head_tilt_max_deg": 2.0, "cp_landing_error_mean_m": 0.01, "cp_landing_error_max_m": 0.025,
         "stance_slip_max_m": 0.005}
DEFAULT_RUNS = ("flat_curve:active", "stairs:active", "stairs_faces:active", "flat_curve:passive", "stairs:passive",
                "stairs_faces:passive", "stairs:passive:500:10", "stairs_faces:passive:500:10",
                "stairs_faces:passive:2000:20", "stairs:passive:200:10", "stairs:passive:100:10")


def summarise(m: dict) -> dict:
    """The worst segment against the issue's measures (stairs: bounds x 2)."""
    L = m["segment_pitch_m"]
    seg = [e for e in m["per_segment"].values() if e["position_error_mean_m"] is not None]
    out = {"completed": m["completed"], "reason": m["reason"], "falls": m["falls"],
           "u_reached_tail": m["u_reached"]["tail"], "u_end": m["u_end"],
           "real_time_factor": m["real_time_factor"]}
    if seg:
        out.update({
            "position_error_mean_frac": max(e["position_error_mean_m"] for e in seg) / L,
            "position_error_max_frac": max(e["position_error_max_m"] for e in seg) / L,
            "orientation_error_mean_deg": max(e["orientation_error_mean_deg"] for e in seg),
            "head_tilt_max_deg": m["per_segment"]["1"]["tilt_max_deg"],
            "cp_landing_error_mean_m": m["feet"]["cp_landing_error_mean_m"],
            "cp_landing_error_max_m": m["feet"]["cp_landing_error_max_m"],
            "stance_slip_max_m": m["feet"]["stance_slip_max_m"]})
        worst = worst_segments(m)
        out["worst_segment"] = {k: (list(v) if v else None) for k, v in worst.items()}
    out["steps_on_faces"] = m["feet"].get("steps_on_faces")
    factor = 2.0 if m["scenario"].startswith("stairs") else 1.0
    out["within_floors"] = bool(m["completed"] and m["falls"] == 0 and seg and all(
        out[k] is not None and out[k] <= v * factor for k, v in FLOORS.items()))
    out["within_goals"] = bool(out["within_floors"] and all(out[k] is not None and out[k] <= v * factor
                                                            for k, v in GOALS.items()))
    return out


SPREAD_KEYS = ("position_error_mean_frac", "position_error_max_frac", "orientation_error_mean_deg", "head_tilt_max_deg",
               "cp_landing_error_mean_m", "cp_landing_error_max_m", "stance_slip_max_m", "steps_on_faces")


def spread(summaries: list) -> dict:
    """Over the runs of one setting (one per seed): {measure: {min, median, max}} of SPREAD_KEYS, and how many
    completed, were inside the floors, inside the goals."""
    out = {"runs": len(summaries), "completed": sum(bool(x.get("completed")) for x in summaries),
           "within_floors": sum(bool(x.get("within_floors")) for x in summaries),
           "within_goals": sum(bool(x.get("within_goals")) for x in summaries)}
    for k in SPREAD_KEYS:
        v = [x[k] for x in summaries if x.get(k) is not None]
        if v:
            out[k] = {"min": min(v), "median": statistics.median(v), "max": max(v)}
    return out


def jobs_of(a) -> list:
    """[(name, setting, run dir, fcp-walk argv)] for every run and seed (name: the setting, with @seedN)."""
    seeds = a.seeds if a.seeds else [None]
    out = []
    for spec in a.runs:
        scenario, mode, *kc = spec.split(":")
        extra = ["--passive-stiffness", kc[0], "--passive-damping", kc[1]] if kc else []
        for seed in seeds:
            d = os.path.join(a.out, "_".join([scenario, mode] + kc) + ("" if seed is None else f"_seed{seed}"))
            noise = (["--perception-noise", repr(a.perception_noise)] if a.perception_noise else []) \
                + ([] if seed is None else ["--perception-seed", str(seed)])
            argv = (["--segments", str(a.segments), "--scenario", scenario, "--intersegment", mode, "--out", d,
                     "--overwrite"] + extra + noise + ([] if a.video else ["--no-video"])
                    + (["--inprocess"] if a.inprocess else [])
                    + [x for bp in a.bridge_param for x in ("--bridge-param", bp)])
            out.append((spec if seed is None else f"{spec}@seed{seed}", spec, d, argv))
    return out


def parse_args(argv=None) -> argparse.Namespace:
    """The options (argparse exits 2 naming a bad one)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/bench_walk")
    ap.add_argument("--segments", type=int, default=10)
    ap.add_argument("--runs", nargs="*", default=list(DEFAULT_RUNS), help="SCENARIO:active|passive ...")
    ap.add_argument("--from-existing", action="store_true", help="only collect the metrics.json already in --out")
    ap.add_argument("--remetric", action="store_true", help="with --from-existing: first recompute each run's "
                    "metrics.json from its walk.mcap with this code (fcp-metrics)")
    ap.add_argument("--video", action="store_true", help="also render each run's walk.gif")
    ap.add_argument("--inprocess", action="store_true", help="fcp-walk --inprocess: the exact twin in one process")
    ap.add_argument("--perception-noise", type=float, default=0.0, metavar="SIGMA_M",
                    help="fcp-walk --perception-noise for every run (default 0)")
    ap.add_argument("--seeds", type=int, nargs="+", metavar="N",
                    help="run every setting once per seed (fcp-walk --perception-seed N; with --perception-noise "
                         "each seed is another draw of the noise) and report the spread: min / median / max")
    ap.add_argument("--jobs", type=int, default=1, help="walks at a time (lockstep: the figures do not depend on it)")
    ap.add_argument("--bridge-param", action="append", default=[], metavar="NAME=VALUE",
                    help="fcp-walk --bridge-param for every run (repeatable; e.g. constraint_solver=mlcp_pgs)")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        ap.error(f"--jobs {a.jobs} is out of range: allowed 1 or more")
    return a


def main(argv=None) -> int:
    a = parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    walk = os.path.join(os.path.dirname(sys.executable), "fcp-walk")
    report = {"segments": a.segments, "floors": FLOORS, "goals": GOALS, "perception_noise_m": a.perception_noise,
              "seeds": a.seeds, "bridge_params": a.bridge_param, "runs": {}}
    jobs = jobs_of(a)

    def run(job):
        """One walk; its output (summary, or why it did not start) goes to DIR.log beside its DIR, so that walks
        run side by side (--jobs) do not mix their progress bars."""
        name, _, d, args = job
        t0 = time.monotonic()
        with open(d + ".log", "w") as log:
            p = subprocess.run([walk] + args, stdout=log, stderr=subprocess.STDOUT)
        print(f"{name}: exit {p.returncode} after {time.monotonic() - t0:.0f} s (output: {d}.log)", file=sys.stderr,
              flush=True)

    if not a.from_existing:
        with concurrent.futures.ThreadPoolExecutor(max_workers=a.jobs) as pool:
            list(pool.map(run, jobs))
    by_setting = {}
    for name, spec, d, _ in jobs:
        path = os.path.join(d, "metrics.json")
        if a.from_existing and a.remetric and os.path.isfile(os.path.join(d, "walk.mcap")):
            subprocess.run([os.path.join(os.path.dirname(sys.executable), "fcp-metrics"), d, "--out", d],
                           stdout=subprocess.DEVNULL)
        if not os.path.isfile(path):
            report["runs"][name] = {"error": "no metrics.json"}
            continue
        with open(path) as f:
            m = json.load(f)
        report["runs"][name] = {"summary": summarise(m), "metrics": m}
        by_setting.setdefault(spec, []).append(report["runs"][name]["summary"])
        print(name, json.dumps(report["runs"][name]["summary"]))
    if a.seeds:
        report["spread"] = {spec: spread(v) for spec, v in by_setting.items()}
        for spec, v in report["spread"].items():
            print(f"spread {spec}: " + json.dumps(v))
    with open(os.path.join(a.out, "bench_walk.json"), "w") as f:
        json.dump(report, f, indent=1)
    print(f"wrote {os.path.join(a.out, 'bench_walk.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
