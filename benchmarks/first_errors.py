"""When a recorded walk went wrong: the first sim time (and the body's u) at which the head's position error on f
exceeds 2, 5 and 20 cm, and at which segments 1, 2, 3, 5 tilt more than 5 deg:

    .venv/bin/python benchmarks/first_errors.py runs/bench_walk/stairs_passive [more runs ...]
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from fcp_bringup.analysis.geometry import body_errors, resolve_u_end  # noqa: E402
from fcp_bringup.analysis.series import WalkSeries  # noqa: E402


def main(argv=None) -> int:
    runs = sys.argv[1:] if argv is None else argv
    if not runs:
        print(__doc__, file=sys.stderr)
        return 2
    for path in runs:
        s = WalkSeries.from_bag(path)
        e = body_errors(s, resolve_u_end(s, s.meta))
        h = e[1]
        for thr in (0.02, 0.05, 0.2):
            i = np.flatnonzero(h.position > thr)
            print(f"{path}: head position error > {thr} m " + (f"first at t = {h.t[i[0]]:.1f} s, head u = "
                                                                 f"{h.u[i[0]]:.2f}" if len(i) else "never"))
        for seg in (1, 2, 3, 5):
            if seg in e:
                k = np.flatnonzero(e[seg].tilt_deg > 5.0)
                print(f"{path}: segment {seg} tilt > 5 deg " + (f"first at t = {e[seg].t[k[0]]:.1f} s" if len(k)
                                                                 else "never"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
