"""Run every benchmark, each in its own process, and print all their tables.

    python bench/run_all.py [--full] [--only core,closed_loop,peers,scaling,soak,batch,camera,lcm]

Quick mode (default, about 2 minutes on 2 shared cores):

| benchmark | command |
|---|---|
| core | ``bench_core.py --quick`` (75x4, N in {10, 27}) |
| closed_loop | ``bench_closed_loop.py --seconds 2 --repeats 2 --no-profile`` |
| peers | ``bench_peers.py --quick`` (75x4) |
| scaling | ``bench_scaling.py`` (n up to 1200) |
| soak | ``soak.py`` (one simulated hour of the plant-free GPR -> DMP chain) |
| batch | ``bench_batch.py --quick`` (local pool vs Dask, 1 and 2 workers; skipped without Dask) |

``--full`` runs each one's full version instead: ``bench_core.py``, ``bench_closed_loop.py``
(5 s x 3 runs + profiles), ``bench_peers.py`` (both sizes), ``bench_scaling.py --full``
(n up to 2000), ``soak.py --full`` (one simulated hour of the HOAP-3 arm at 1 kHz),
``bench_batch.py`` (larger batches); this takes
about 20 minutes. JSON goes to ``bench/results/run_all_quick/`` or ``bench/results/run_all_full/``
(so a quick run never overwrites a full run's files), and the whole output to ``output.txt``
there. Exits non-zero if any benchmark failed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent

# name -> (script, quick arguments, full arguments, JSON file name)
BENCHMARKS = {
    "core": ("bench_core.py", ["--quick"], [], "core.json"),
    "closed_loop": ("bench_closed_loop.py", ["--seconds", "2", "--repeats", "2", "--no-profile"], [],
                    "closed_loop.json"),
    "peers": ("bench_peers.py", ["--quick"], [], "peers.json"),
    "scaling": ("bench_scaling.py", [], ["--full"], "scaling.json"),
    "soak": ("soak.py", [], ["--full"], "soak.json"),
    "batch": ("bench_batch.py", ["--quick"], [], "batch.json"),
    "camera": ("bench_camera.py", ["--quick"], [], "camera.json"),
    "lcm": ("bench_lcm.py", ["--seconds", "1", "--repeats", "1"], [], "lcm.json"),
}


def _loadavg() -> str:
    try:
        return "/".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def run_one(name: str, full: bool, out_dir: Path, log) -> tuple[int, float]:
    script, quick_args, full_args, json_name = BENCHMARKS[name]
    cmd = [sys.executable, "-u", str(BENCH / script), *(full_args if full else quick_args),
           "--out", str(out_dir / json_name)]
    banner = (f"\n{'=' * 100}\n== {name}: {' '.join(Path(c).name if i < 2 else c for i, c in enumerate(cmd))}"
              f"\n== load average {_loadavg()}\n{'=' * 100}\n")
    sys.stdout.write(banner)
    log.write(banner)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=str(BENCH.parent), bufsize=1)
    for line in proc.stdout:
        sys.stdout.write(line)
        log.write(line)
    rc = proc.wait()
    return rc, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="each benchmark's full version (~20 min)")
    ap.add_argument("--only", default=",".join(BENCHMARKS),
                    help=f"comma-separated subset of {','.join(BENCHMARKS)}")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        ap.error(f"unknown benchmark(s) {unknown}; choose from {list(BENCHMARKS)}")
    out_dir = BENCH / "results" / ("run_all_full" if args.full else "run_all_quick")
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = []
    with open(out_dir / "output.txt", "w") as log:
        for name in names:
            rc, seconds = run_one(name, args.full, out_dir, log)
            summary.append((name, rc, seconds))
        lines = ["", "=" * 100, f"== run_all ({'full' if args.full else 'quick'}): load average {_loadavg()}"]
        lines += [f"==   {name:12s} {'ok' if rc == 0 else f'FAILED (exit {rc})':18s} {seconds:7.1f} s"
                  for name, rc, seconds in summary]
        lines += [f"==   total {sum(s for _, _, s in summary):.0f} s; JSON and output.txt in {out_dir}", ""]
        text = "\n".join(lines)
        print(text)
        log.write(text + "\n")
    return 0 if all(rc == 0 for _, rc, _ in summary) else 1


if __name__ == "__main__":
    sys.exit(main())
