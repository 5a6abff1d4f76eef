"""The package against the command line: each solution's table, an edited model, errors."""

import subprocess

import numpy as np
import pytest

import flexmb

THREE_BEAM = "models/three_beam.toml"


def assert_same_table(result, columns, table, tol=1e-12):
    assert result.columns == columns
    assert result.states.shape == table.shape
    scale = np.maximum(np.abs(table), 1.0)
    worst = np.max(np.abs(result.states - table) / scale)
    assert worst <= tol, f"largest relative difference {worst:.3e}"


@pytest.mark.parametrize(
    "solution, extra",
    [
        ("zero", {}),
        ("perturbed", {}),
        ("perturbed", {"first_order": "free_joint", "control": False}),
        ("nonlinear", {}),
        ("nonlinear", {"path": "generic", "integrator": "dop853", "rtol": 1e-9}),
    ],
)
def test_each_solution_gives_the_cli_table(root, run_cli, solution, extra):
    flags = []
    for k, v in extra.items():
        if isinstance(v, bool):
            v = "on" if v else "off"
        elif isinstance(v, str):
            v = v.replace("_", "-")
        flags += [f"--{k.replace('_', '-')}", v]
    code, err, columns, table = run_cli(
        "simulate", root / THREE_BEAM, "--solution", solution, "--t-end", 1, *flags
    )
    assert code == 0, err
    m = flexmb.Model.load(root / THREE_BEAM)
    r = m.simulate(solution=solution, t_end=1.0, **extra)
    assert_same_table(r, columns, table)
    assert r["t"][-1] == 1.0
    assert r.generated == (extra.get("path") != "generic")
    assert ("generated" if r.generated else "generic") == r.path.split(" ")[0]


def test_an_edited_number_runs_as_the_edited_file_on_the_generated_path(root, run_cli, tmp_path):
    m = flexmb.Model.load(root / THREE_BEAM)
    assert m.get("beam2.length") == 10.0
    m.set("beam2.length", 9.5).set("maneuver.profile.amplitude", 80.0)
    assert m.get("beam2.length") == 9.5
    edited = tmp_path / "edited.toml"
    edited.write_text(m.text)
    code, err, columns, table = run_cli(
        "simulate", edited, "--solution", "perturbed", "--t-end", 1
    )
    assert code == 0, err
    r = m.simulate(solution="perturbed", t_end=1.0)
    assert_same_table(r, columns, table)
    # The generated code takes the numbers as inputs: no rebuild, still the generated path.
    assert r.generated and "same structure" in r.path
    # And the numbers did change the run.
    base = flexmb.Model.load(root / THREE_BEAM).simulate(solution="perturbed", t_end=1.0)
    assert abs(base["beam2.tip.y"][-1] - r["beam2.tip.y"][-1]) > 1e-3


def test_a_broken_model_raises_the_cli_message(root, cli, tmp_path):
    text = (root / THREE_BEAM).read_text().replace("length = 10.0", "length = -10.0", 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    p = subprocess.run([str(cli), "check", str(bad)], capture_output=True, text=True)
    assert p.returncode != 0
    with pytest.raises(flexmb.ModelError) as e:
        flexmb.Model.load(bad)
    assert p.stderr.strip() == "error: " + str(e.value)
    assert e.value.file == str(bad)
    assert e.value.line is not None and e.value.fix
    with pytest.raises(flexmb.ModelError):
        flexmb.Model.from_toml("name = 3\n")


def test_a_refused_number_leaves_the_model_as_it_was(root):
    m = flexmb.Model.load(root / THREE_BEAM)
    with pytest.raises(flexmb.ModelError, match="setting beam2.length = -1") as e:
        m.set("beam2.length", -1.0)
    assert e.value.line is None and e.value.fix and e.value.file == m.source
    assert m.get("beam2.length") == 10.0
    with pytest.raises(flexmb.FlexmbError, match="beam9"):
        m.set("beam9.length", 1.0)
    with pytest.raises(ValueError, match="solution"):
        m.simulate(solution="first")
    with pytest.raises(flexmb.FlexmbError, match="rtol must be a positive number"):
        m.simulate(solution="nonlinear", rtol=-1.0)


def test_a_stopped_run_raises_with_when_and_why(root, run_cli):
    m = flexmb.Model.load(root / THREE_BEAM)
    args = dict(solution="nonlinear", torque_scale=1e4, t_end=2.0)
    with pytest.raises(flexmb.RunError) as e:
        m.simulate(**args)
    assert e.value.t is not None and 0.0 < e.value.t < 2.0
    code, err, _, _ = run_cli(
        "simulate", root / THREE_BEAM, "--solution", "nonlinear", "--torque-scale", 1e4,
        "--t-end", 2
    )
    assert code != 0
    # The CLI's first line of the message, from the same run.
    assert str(e.value).splitlines()[0] in err


def test_check_prints_what_the_cli_prints(root, cli):
    p = subprocess.run([str(cli), "check", str(root / THREE_BEAM)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert flexmb.Model.load(root / THREE_BEAM).check() == p.stdout
    assert "three_beam" in flexmb.GENERATED_MODELS


def test_a_result_is_a_pandas_table_with_the_states_csv_columns(root):
    import pandas as pd

    r = flexmb.Model.load(root / THREE_BEAM).simulate(solution="zero", t_end=0.5)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == r.columns
    assert np.array_equal(df["beam2.theta.3"].to_numpy(), r["beam2.theta.3"])
    with pytest.raises(KeyError, match="states.csv"):
        r["beam2.nothing"]
