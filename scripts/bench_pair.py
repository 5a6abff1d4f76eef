"""Times two builds of flexmb against each other: `flexmb bench MODEL --json` of each binary, in
alternating runs (before, after, before, after, ...), so that a slow state of the computer falls
on both. Prints, per solution, the range over the runs of the generated rhs (ns), the generic
rhs (ns) and their ratio (the bench's own paired ratio), as a Markdown table.

    python3 scripts/bench_pair.py --before OLD/target/release/flexmb \
        --before-dir OLD --after target/release/flexmb [--model models/three_beam.toml] [--runs 3]

`--before-dir` is the checkout the old binary runs in (its `models/` and generated code match
it); the new one runs in the current directory. Build the old one from a worktree:
`git worktree add ../old <commit> && (cd ../old && CARGO_TARGET_DIR=../target-old cargo build
--release --bin flexmb)`.
"""
import argparse
import json
import subprocess


def bench(binary, cwd, model):
    out = subprocess.run([binary, "bench", model, "--json"], cwd=cwd, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)["solutions"]


def span(values, digits=1):
    lo, hi = min(values), max(values)
    fmt = f"{{:.{digits}f}}"
    return fmt.format(lo) if lo == hi else f"{fmt.format(lo)}-{fmt.format(hi)}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", required=True)
    ap.add_argument("--before-dir", required=True)
    ap.add_argument("--after", required=True)
    ap.add_argument("--model", default="models/three_beam.toml")
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    runs = {"before": [], "after": []}
    for _ in range(a.runs):
        runs["before"].append(bench(a.before, a.before_dir, a.model))
        runs["after"].append(bench(a.after, ".", a.model))
    print(f"{a.model}, {a.runs} alternating runs of `flexmb bench --json` each\n")
    print("| solution | build | generated rhs (ns) | generic rhs (ns) | ratio |")
    print("|---|---|---:|---:|---:|")
    for sol in runs["after"][0]:
        for which in ("before", "after"):
            r = [run[sol] for run in runs[which] if sol in run]
            if not r:
                continue
            print(f"| {sol} | {which} | {span([x['generated_rhs_ns'] for x in r])} | "
                  f"{span([x['generic_rhs_ns'] for x in r], 0)} | "
                  f"{span([x['ratio'] for x in r])}x |")


if __name__ == "__main__":
    main()
