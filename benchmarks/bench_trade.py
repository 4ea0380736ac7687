"""Speed-up of a trade study on 2 local worker processes over 1, and the wall time per point.

Default study: the ascent's S_ref trade (studies/trade_sref.yaml) at 4 values, 275-350 m^2, without warm starts
(so the four points form one wave and can all run side by side); a point, a full NLP with refinement, costs
about 9 s, well above the ~2 s a worker takes to start. Any study with a trade section can be given instead
(`--quick`: the tests' brachistochrone trade at 4 values of g, 0.7 s a point, where starting the workers costs
more than the points: a speed-up below 1). The trade
runs serially, then on 2 workers, into temporary directories; the two trade.csv files must be identical. The
last line is one JSON object.

    python benchmarks/bench_trade.py [STUDY.yaml] [--workers 2] [--quick]
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TESTS = os.path.join(ROOT, "tests")

DEFAULT = """extends: {base}
study: bench_trade
trade:
  grid:
    S_ref: {{from: 275 m**2, to: 350 m**2, points: 4}}
  warm_start: false
outputs: {{recorder: false, figures: [png]}}
"""

QUICK = """extends: {base}
study: bench_trade_quick
phases:
  p0: {{segments: 8, control_nodes: 3, steps_per_segment: 16, path_points: 5}}
trade:
  grid:
    g: {{values: [6 m/s**2, 8 m/s**2, 12 m/s**2, 14 m/s**2], from: null, to: null, points: null}}
  warm_start: false
outputs: {{recorder: false, figures: [png]}}
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", help="a study with a trade section (default: see above)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="the tests' brachistochrone trade instead of the ascent's")
    args = ap.parse_args(argv)
    from mdo.blas_threads import limit_blas_threads

    limit_blas_threads()  # one BLAS thread, as the platform's own runs have
    warnings.filterwarnings("ignore")
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    logging.basicConfig(level=logging.WARNING)
    sys.path.insert(0, TESTS)  # the brachistochrone ODE (spawned workers inherit sys.path)
    with tempfile.TemporaryDirectory(prefix="bench-trade-") as tmp:
        os.environ["OPENMDAO_WORKDIR"] = tmp
        from mdo.study import load
        from mdo.study.results import read_table_csv
        from mdo.study.trade import run_trade

        path = args.study
        if path is None:
            path = os.path.join(tmp, "bench_trade.yaml")
            with open(path, "w") as fh:
                if args.quick:
                    fh.write(QUICK.format(base=os.path.join(TESTS, "studies", "trade_brachistochrone.yaml")))
                else:
                    fh.write(DEFAULT.format(base=os.path.join(ROOT, "studies", "trade_sref.yaml")))
        study = load(path)
        walls, per_point = {}, {}
        for w in (1, args.workers):
            out = os.path.join(tmp, f"w{w}")
            t0 = time.perf_counter()
            s = run_trade(study, workers=w, out=out, progress=False)
            walls[w] = time.perf_counter() - t0
            per_point[w] = dict(zip(*read_table_csv(os.path.join(out, "timing.csv")).values()))
            with open(os.path.join(out, "trade.csv"), "rb") as fh:
                csv = fh.read()
            if w == 1:
                ref, certified, n = csv, s["certified"], s["planned"]
        same = csv == ref
    speedup = walls[1] / walls[args.workers]
    print(f"trade {study.name}: {n} points, {certified} certified, waves "
          f"{sorted({p['wave'] for p in s['points']})}")
    print(f"{'point':6s} {'wall 1 worker (s)':>18s} {f'wall {args.workers} workers (s)':>19s}")
    for pid in per_point[1]:
        print(f"{pid:6s} {per_point[1][pid]:18.2f} {per_point[args.workers][pid]:19.2f}")
    print(f"whole trade: {walls[1]:.1f} s on 1 worker, {walls[args.workers]:.1f} s on {args.workers}: "
          f"speed-up {speedup:.2f}; trade.csv identical: {same}; cores: {os.cpu_count()}")
    print(json.dumps({"study": study.name, "points": n, "certified": certified, "workers": args.workers,
                      "wall_1_s": round(walls[1], 2), f"wall_{args.workers}_s": round(walls[args.workers], 2),
                      "speedup": round(speedup, 3),
                      "mean_point_wall_1_s": round(sum(per_point[1].values()) / n, 3),
                      f"mean_point_wall_{args.workers}_s": round(sum(per_point[args.workers].values()) / n, 3),
                      "trade_csv_identical": same, "cpu_count": os.cpu_count()}))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
