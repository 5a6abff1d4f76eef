#!/usr/bin/env python3
"""Runs per second of the three-beam maneuver (perturbed, feedback on, the model's 10 s):
`flexmb sweep` on all cores against the same runs one at a time, each a `flexmb simulate`
process, and the Python package's sweep. Prints a Markdown table (docs/performance.md,
"Sweeps").

    python3 scripts/sweep_rate.py [--runs N] [--cli target/release/flexmb]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "three_beam.toml"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=32)
    ap.add_argument("--cli", default=str(ROOT / "target" / "release" / "flexmb"))
    a = ap.parse_args()
    n = a.runs
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = tmp / "sweep.toml"
        spec.write_text(
            f'runs = {n}\nseed = 3\nsolution = "perturbed"\ncontrol = true\n'
            '[[vary]]\npath = "beam2.density"\nnormal = { mean = 2700.0, std = 50.0 }\n'
        )
        rows = []
        start = time.perf_counter()
        for i in range(n):
            subprocess.run(
                [a.cli, "simulate", str(MODEL), "--solution", "perturbed", "--control", "on",
                 "--no-compare-control", "--no-plots", "--quiet", "--out", str(tmp / f"one_{i}")],
                check=True,
            )
        one = time.perf_counter() - start
        rows.append(("one `flexmb simulate` process per run, one after another", one))
        start = time.perf_counter()
        subprocess.run(
            [a.cli, "sweep", str(MODEL), "--spec", str(spec), "--out", str(tmp / "sweep"), "--quiet"],
            check=True, stdout=subprocess.DEVNULL,
        )
        rows.append((f"`flexmb sweep` on {os.cpu_count()} cores", time.perf_counter() - start))
        try:
            import flexmb
        except ImportError:
            flexmb = None
        if flexmb is not None:
            start = time.perf_counter()
            r = flexmb.sweep(MODEL, spec)
            assert all(s == "ok" for s in r.status)
            rows.append(("`flexmb.sweep` from Python (same cores)", time.perf_counter() - start))
    print(f"| {n} runs of the three-beam maneuver (perturbed, feedback on, 10 s) | wall (s) | runs/s | vs one at a time |")
    print("| --- | --- | --- | --- |")
    for what, wall in rows:
        print(f"| {what} | {wall:.2f} | {n / wall:.2f} | {one / wall:.2f} |")


if __name__ == "__main__":
    sys.exit(main())
