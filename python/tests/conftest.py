"""Shared fixtures: the repository, the `flexmb` command line this build made, and a runner
that returns a CLI run's states.csv as arrays."""

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def cli() -> Path:
    """The command line of this build (`cargo build --release` makes it); `FLEXMB_CLI` names
    another."""
    path = Path(os.environ.get("FLEXMB_CLI", ROOT / "target" / "release" / "flexmb"))
    assert path.exists(), f"{path} is missing: run `cargo build --release` first"
    return path


def read_states(path: Path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


@pytest.fixture
def run_cli(cli, tmp_path):
    """`flexmb ARGS --out DIR --no-plots --quiet`: (returncode, stderr, columns, table)."""

    def run(*args, out="run"):
        out_dir = tmp_path / out
        p = subprocess.run(
            [str(cli), *map(str, args), "--no-plots", "--quiet", "--out", str(out_dir)],
            capture_output=True,
            text=True,
        )
        if p.returncode != 0:
            return p.returncode, p.stderr, None, None
        columns, table = read_states(out_dir / "states.csv")
        return 0, p.stderr, columns, table

    return run
