"""Demo: generalize synthetic minimum-jerk reaches to new targets with MPG (and RTG).

Builds a database of minimum-jerk Cartesian reaches from one start point to targets on a
3 x 3 x 3 grid (3 cm apart; durations grow with distance, the path bulges more with x),
fits MPG, generalizes to the centres of the grid cells (between all training targets), and
prints the goal, duration and path errors next to RTG's and the query times.

    python scenarios/demo.py [--n-basis 18] [--out results/demo]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import drake_dmp as dd

START = np.array([0.05, -0.10, 0.10])


def reach(target, *, dt: float = 0.002):
    """A minimum-jerk reach to ``target`` with an upward bump; returns (t, y)."""
    target = np.asarray(target, dtype=float)
    duration = 0.8 + 2.0 * np.linalg.norm(target - START)
    t = np.linspace(0.0, duration, int(round(duration / dt)) + 1)
    p, _, _ = dd.minimum_jerk(START, target, duration=duration, t=t)
    bump = np.sin(np.pi * t / duration) ** 2 * 0.04 * (1.0 + 2.0 * target[0])
    return t, p + bump[:, None] * np.array([0.0, 0.0, 1.0])


def grid(origin, shape, spacing=0.03):
    axes = [origin[i] + spacing * np.arange(shape[i]) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-basis", type=int, default=18)
    parser.add_argument("--out", type=Path, default=Path("results/demo"))
    args = parser.parse_args(argv)

    train = grid((0.30, -0.03, 0.15), (3, 3, 3))
    test = grid((0.315, -0.015, 0.165), (2, 2, 2))
    db = dd.TrajectoryDatabase([dd.Example(query=q, t=reach(q)[0], y=reach(q)[1]) for q in train])
    print(f"database: {db}")

    start = time.perf_counter()
    mpg = dd.MPG.fit(db, n_basis=args.n_basis)
    print(f"MPG fit in {time.perf_counter() - start:.2f} s; {mpg.hyperparams}")
    rtg = dd.RTG.fit(db, n_basis=args.n_basis)
    print(f"{rtg}")

    rows = []
    for q in test:
        t, y = reach(q)
        row = {"query": q.tolist()}
        for name, model in (("mpg", mpg), ("rtg", rtg)):
            t0 = time.perf_counter()
            params = model.query(q)
            row[f"{name}_query_us"] = 1e6 * (time.perf_counter() - t0)
            row[f"{name}_goal_error_mm"] = 1e3 * float(np.linalg.norm(params.g - y[-1]))
            row[f"{name}_tau_error_ms"] = 1e3 * abs(params.tau - t[-1])
            row[f"{name}_path_error_mm"] = 1e3 * dd.trajectory_error(params, t, y)[0]
        rows.append(row)

    print("\nquery (m)                goal error (mm)   path error (mm)   query time (us)")
    print("                          MPG     RTG       MPG     RTG       MPG      RTG")
    for r in rows:
        q = ", ".join(f"{v:.3f}" for v in r["query"])
        print(f"({q})   {r['mpg_goal_error_mm']:6.3f}  {r['rtg_goal_error_mm']:6.3f}    "
              f"{r['mpg_path_error_mm']:6.3f}  {r['rtg_path_error_mm']:6.3f}    "
              f"{r['mpg_query_us']:6.0f}  {r['rtg_query_us']:8.0f}")
    summary = {key: float(np.mean([r[key] for r in rows])) for key in rows[0] if key != "query"}
    print("\nmean: " + ", ".join(f"{k} = {v:.3f}" for k, v in summary.items()))

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "demo.json").write_text(json.dumps({"n_basis": args.n_basis, "rows": rows, "mean": summary},
                                                   indent=2))
    print(f"wrote {args.out / 'demo.json'}")
    return summary


if __name__ == "__main__":
    main()
