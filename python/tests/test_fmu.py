"""The FMU of `flexmb fmu`, checked by a real FMI client (fmpy): it validates, and its outputs
with zero inputs are `flexmb simulate --integrator rk4 --dt 1e-3`'s states.csv."""

import subprocess

import fmpy
from fmpy.validation import validate_fmu
import numpy as np
import pytest

THREE_BEAM = "models/three_beam.toml"


def export(cli, model, out, *flags):
    p = subprocess.run(
        [str(cli), "fmu", str(model), *flags, "--out", str(out)], capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    return next(out.glob("*.fmu")), p.stdout


def compare(result, columns, table, tol=1e-9, what=""):
    assert len(result) == len(table)
    assert np.allclose(result["time"], table[:, 0], rtol=0, atol=1e-12)
    worst = 0.0
    for j, name in enumerate(columns[1:], start=1):
        worst = max(worst, np.max(np.abs(result[name] - table[:, j]) / np.maximum(1.0, np.abs(table[:, j]))))
    print(f"FMU against the CLI's rk4 run{what}: largest difference {worst:.2e} of a column's size")
    assert worst <= tol, worst


@pytest.mark.parametrize("solution", ["nonlinear", "perturbed", "zero"])
def test_the_fmu_validates_and_steps_the_cli_rk4_run(root, cli, run_cli, tmp_path, solution):
    fmu, said = export(cli, root / THREE_BEAM, tmp_path / "fmu", "--solution", solution)
    assert "path: generated" in said
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    names = {v.name: v for v in md.modelVariables}
    assert names["maneuver.torque"].causality == "input"
    assert names["beam2.length"].causality == "parameter"
    # The zero order has no elastic motion for the actuators: no force inputs there.
    forces = [n for n, v in names.items() if v.causality == "input" and n.endswith(".force")]
    assert len(forces) == (0 if solution == "zero" else 6)
    code, err, columns, table = run_cli(
        "simulate", root / THREE_BEAM, "--solution", solution, "--integrator", "rk4",
        "--dt", "1e-3", "--t-end", 1, "--no-compare-control",
    )
    assert code == 0, err
    outputs = columns[1:]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == outputs
    result = fmpy.simulate_fmu(
        str(fmu), stop_time=1.0, output_interval=0.02, output=outputs, step_size=0.02
    )
    compare(result, columns, table, what=f" ({solution})")


def test_a_parameter_set_in_the_fmu_is_the_edited_file(root, cli, run_cli, tmp_path):
    fmu, _ = export(cli, root / THREE_BEAM, tmp_path / "fmu")
    text = (root / THREE_BEAM).read_text()
    i = text.index('name = "beam2"')
    j = text.index("length = 10.0", i)
    edited = tmp_path / "edited.toml"
    edited.write_text(text[:j] + "length = 9.5" + text[j + len("length = 10.0") :])
    code, err, columns, table = run_cli(
        "simulate", edited, "--solution", "nonlinear", "--integrator", "rk4", "--dt", "1e-3",
        "--t-end", 0.5, "--no-compare-control",
    )
    assert code == 0, err
    result = fmpy.simulate_fmu(
        str(fmu), stop_time=0.5, output_interval=0.02, output=columns[1:], step_size=0.02,
        start_values={"beam2.length": 9.5},
    )
    compare(result, columns, table)


def test_a_step_the_run_cannot_take_is_discarded_at_the_last_good_time(root, cli, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi1 import FMICallException

    fmu, _ = export(cli, root / THREE_BEAM, tmp_path / "fmu")
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert inputs[0] == "maneuver.torque" and sum(n.endswith(".force") for n in inputs) == 6
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    # Outputs can be read in the initialization: the model's initial state.
    assert slave.getReal([vr["beam2.R.x"]])[0] == pytest.approx(5.0)
    slave.exitInitializationMode()
    slave.setReal([vr["maneuver.torque"]], [1e7])
    t, status = 0.0, None
    try:
        for _ in range(200):
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=0.02)
            t += 0.02
    except FMICallException as e:
        status = e.status
    assert status == 2, "fmi2Discard"
    last = slave.getRealStatus(2)
    assert 0.0 <= t <= last < t + 0.02
    slave.terminate()
    slave.freeInstance()
