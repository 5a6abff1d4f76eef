"""Sweeps from Python: the CLI's summary.csv, on this machine's cores and on a Dask cluster."""

import csv
import subprocess

import numpy as np
import pytest

import flexmb

SPEC = {
    "seed": 7,
    "solution": "perturbed",
    "control": True,
    "t_end": 0.5,
    "vary": [
        {"path": "beam2.density", "normal": {"mean": 2700.0, "std": 60.0}},
        {"path": "maneuver.profile.amplitude", "values": [90.0, 110.0]},
        {"path": "beam3.length", "values": [9.5, 10.0, 10.5]},
    ],
}


@pytest.fixture(scope="module")
def cli_summary(root, cli, tmp_path_factory):
    spec = tmp_path_factory.mktemp("spec") / "sweep.toml"
    spec.write_text(flexmb._toml_of(SPEC))
    out = tmp_path_factory.mktemp("sweep")
    p = subprocess.run(
        [str(cli), "sweep", str(root / "models/three_beam.toml"), "--spec", str(spec),
         "--out", str(out), "--quiet"],
        capture_output=True, text=True,
    )
    assert p.returncode == 0, p.stderr
    with open(out / "summary.csv") as f:
        rows = list(csv.reader(f))
    return spec, rows[0], rows[1:]


def assert_same_summary(result, header, rows):
    assert result.columns == header
    assert len(result) == len(rows) == 6
    numeric = [c for c in header if c not in ("status", "path", "wall_s")]
    for i, row in enumerate(rows):
        cells = dict(zip(header, row))
        assert result.status[i] == cells["status"]
        assert result.path[i] == cells["path"] == "generated"
        for c in numeric:
            assert result[c][i] == pytest.approx(float(cells[c]), rel=1e-12, abs=1e-300), c


def test_a_sweep_from_python_gives_the_cli_summary(root, cli_summary):
    spec, header, rows = cli_summary
    r = flexmb.sweep(root / "models/three_beam.toml", spec)
    assert_same_summary(r, header, rows)
    # The dict spec is the same sweep.
    r2 = flexmb.sweep(root / "models/three_beam.toml", SPEC)
    assert np.array_equal(r2.table[:, :-1], r.table[:, :-1], equal_nan=True)
    # Run i alone, as a worker runs it, is row i.
    s = flexmb.Sweep(root / "models/three_beam.toml", spec)
    values, status, path, metrics = s.run(4)
    assert values == s.draws(4) and status == "ok"
    assert np.array_equal(np.array(metrics[:-1]), r.table[4, 6:-1])


def test_a_sweep_on_a_dask_cluster_of_worker_processes_gives_the_same_table(root, cli_summary):
    import distributed
    spec, header, rows = cli_summary
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        r = flexmb.sweep(root / "models/three_beam.toml", spec, client=client, chunk=1)
        workers = client.run(lambda: __import__("os").getpid())
    assert len(set(workers.values())) == 2
    assert_same_summary(r, header, rows)


def test_a_bad_sweep_raises_the_cli_message(root):
    bad = dict(SPEC, vary=[{"path": "beam2.length", "normal": {"mean": 1.0, "std": 0.5}}])
    with pytest.raises(flexmb.FlexmbError, match="can draw .* which the model refuses"):
        flexmb.sweep(root / "models/three_beam.toml", bad)
    with pytest.raises(flexmb.FlexmbError, match="no runs"):
        flexmb.sweep(root / "models/three_beam.toml", {"solution": "zero"})
