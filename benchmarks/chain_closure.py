"""The desired bodies' turns and tilts (eq. 19's direction, `gait.desired_direction: chain`) and the joint gaps they
close, along a scenario's schedule: the plan only, no walk, no physics.

    PYTHONPATH=. .venv/bin/python benchmarks/chain_closure.py --scenario stairs --segments 10 --at 40 123 \
        [--out FILE.json]

At each sim time --at: every body's u(s, t) (fcp_common.schedule, the config's gait.body_spacing), its plan-view
turn and its tilt (degrees, head first; fcp_segment.desired_direction.chain_turns / chain_tilts with the config's
gait.chain_turn_weight, over the whole chain: what every segment computes for S <= CHAIN_WINDOW + 1), and each
joint's gap between bodies tangent to f (mm: across f in plan view, and along the bodies' vertical normal: the
components the turns and the tilts close, fcp_segment.desired_direction.gaps_across / gaps_up).
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import walk_probe_cli  # noqa: E402

from fcp_common.schedule import body_us, joint_gaps, spacing_for  # noqa: E402
from fcp_segment.desired_direction import chain_tilts, chain_turns, gaps_across, gaps_up  # noqa: E402


def closure_at(plan, t: float) -> dict:
    """The chain's closure at sim time t (module docstring) as a dict of lists."""
    g = plan.robot.gait
    L = plan.robot.segment_pitch
    us = body_us(plan.trajectory, plan.u0, plan.scenario.du, t, L, spacing_for(g.body_spacing, "active"))
    gaps, mean = joint_gaps(plan.trajectory, us, L)
    turns = np.degrees(chain_turns(plan.trajectory, us, L, g.chain_turn_weight))
    tilts = np.degrees(chain_tilts(plan.trajectory, us, L, g.chain_turn_weight))

    def rounded(xs, digits=3):
        return [round(float(x), digits) for x in xs]
    return {"t": t, "u": rounded(us, 4), "turn_deg": rounded(turns), "tilt_deg": rounded(tilts),
            "gap_across_mm": rounded(1e3 * gaps_across(gaps, mean)),
            "gap_vertical_mm": rounded(1e3 * gaps_up(gaps, mean))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="stairs")
    ap.add_argument("--segments", type=int, default=10)
    ap.add_argument("--at", type=float, nargs="+", default=[40.0, 123.0], help="sim times [s]")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    if any(t < 0 for t in a.at):
        print(f"chain_closure: --at = {a.at}: every time must be >= 0 s", file=sys.stderr)
        return 2
    plan = walk_probe_cli.checked_plan(a.scenario, a.segments, "chain_closure")
    if plan is None:
        return 2
    rows = [closure_at(plan, t) for t in a.at]
    for r in rows:
        print(f"t = {r['t']:.1f} s")
        for key in ("u", "turn_deg", "tilt_deg", "gap_across_mm", "gap_vertical_mm"):
            print(f"  {key:16s}" + " ".join(f"{x:7.2f}" for x in r[key]))
    walk_probe_cli.write_json(a.out, {"scenario": a.scenario, "segments": a.segments, "samples": rows})
    if a.out:
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
