"""``fcp-metrics BAG [--out DIR]``: metrics.json, errors.png and path.png from a recording alone.

The run description (scenario, completed, reason, times, control_dt, recorder drop report, ...) is the one the
recorder stored in the bag (MCAP metadata record ``fcp_walker``), so the result equals the metrics.json that
``fcp-walk`` wrote live. ``--recover`` reads a bag whose recorder was killed (no summary; its run description is
then usually missing: pass it with ``--meta FILE``).

Exit status (fcp_bringup.exitcodes): 0 done; 2 the bag cannot be read (not an MCAP file, missing), an argument
is wrong or --out cannot be written; 3 the bag is truncated or corrupted (--recover reads what is intact).
"""
import argparse
import json
import os
import sys
from typing import List, Optional

from .. import exitcodes
from ..recording.bag import BagError, BagReader, CorruptBagError, TruncatedBagError, resolve_mcap
from .outputs import write_outputs
from .series import WalkSeries


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fcp-metrics", description="Recompute metrics.json, errors.png and "
                                                                "path.png from a recording.")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    p.add_argument("--out", metavar="DIR", help="output directory (default: the bag's directory)")
    p.add_argument("--recover", action="store_true",
                   help="read a truncated bag (recorder killed): every complete chunk")
    p.add_argument("--meta", metavar="FILE", help="JSON run description; its keys override the stored ones")
    p.add_argument("--no-plots", action="store_true", help="write metrics.json only")
    p.add_argument("--quiet", action="store_true", help="do not print the metrics")
    return p


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        mcap_path = resolve_mcap(args.bag)
        if not args.recover:
            BagReader(args.bag).verify()              # damage in chunks the metrics do not read is damage too
        series = WalkSeries.from_bag(args.bag, recover=args.recover)
    except (TruncatedBagError, CorruptBagError) as exc:
        print(f"fcp-metrics: {exc}", file=sys.stderr)
        return exitcodes.DAMAGED
    except (BagError, OSError, ValueError) as exc:
        print(f"fcp-metrics: {exc}", file=sys.stderr)
        return exitcodes.USAGE
    if series.note:
        print(f"fcp-metrics: {series.note}", file=sys.stderr)
    meta = dict(series.meta or {})
    if series.meta is None:
        print(f"fcp-metrics: {args.bag} holds no run description (record 'fcp_walker'): scenario, completed, "
              f"reason and times are unknown", file=sys.stderr)
    if args.meta:
        try:
            with open(args.meta, encoding="utf-8") as f:
                extra = json.load(f)
        except (OSError, ValueError) as exc:
            print(f"fcp-metrics: --meta {args.meta}: {exc}", file=sys.stderr)
            return exitcodes.USAGE
        if not isinstance(extra, dict):
            print(f"fcp-metrics: --meta {args.meta}: expected a JSON object", file=sys.stderr)
            return exitcodes.USAGE
        meta.update(extra)
    out = args.out or os.path.dirname(os.path.abspath(mcap_path))
    try:
        m = write_outputs(series, meta, out, plots=not args.no_plots)
    except OSError as exc:
        print(f"fcp-metrics: --out {out}: cannot write the outputs: {exc}", file=sys.stderr)
        return exitcodes.USAGE
    if not args.quiet:
        print(json.dumps(m, indent=2))
    print(f"fcp-metrics: wrote {os.path.join(out, 'metrics.json')}"
          + ("" if args.no_plots else ", errors.png, path.png"), file=sys.stderr)
    return exitcodes.OK


if __name__ == "__main__":
    sys.exit(main())
