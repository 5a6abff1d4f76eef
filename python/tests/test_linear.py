"""Linearizations and the stepper, each against another path of the code."""

import re

import numpy as np
import pytest

import flexmb

THREE_BEAM = "models/three_beam.toml"


@pytest.mark.parametrize("form", ["paper", "free_joint"])
def test_first_order_a_is_the_perturbed_solutions_jacobian(root, form):
    m = flexmb.Model.load(root / THREE_BEAM)
    lin = m.linearize([0.0, 1.0, 2.0, 2.0], first_order=form)
    n = lin.a.shape[1]
    assert lin.a.shape == (4, n, n) and lin.b.shape[:2] == (4, n) and lin.b.shape[2] == 6
    assert len(lin.states) == n
    # The perturbed solution's Jacobian (dual numbers or differences, another path) at t = 0:
    # its first-order block is A(0).
    jac, names = m.jacobian(t=0.0, solution="perturbed", control=False, first_order=form)
    n0 = jac.shape[0] - n
    assert [s.removesuffix(" (first order)") for s in names[n0:]] == lin.states
    assert np.max(np.abs(jac[n0:, n0:] - lin.a[0])) <= 1e-10 * np.max(np.abs(lin.a[0]))
    # The torque switches at t = 2 s: the system changes along the maneuver.
    assert np.max(np.abs(lin.a[1] - lin.a[0])) > 0


def test_nonlinear_jacobian_has_the_structures_modes_that_check_prints(root):
    m = flexmb.Model.load(root / THREE_BEAM)
    jac, names = m.jacobian(control=False)
    assert jac.shape == (len(names), len(names))
    w = np.linalg.eigvals(jac)
    hz = np.sort(np.abs(w.imag[w.imag > 1e-6])) / (2 * np.pi)
    line = next(l for l in m.check().splitlines() if "modes at the initial state" in l)
    printed = [float(v) for v in re.search(r"elastic: ([0-9., ]+) Hz", line).group(1).split(", ")]
    assert len(printed) >= 4
    for p, f in zip(printed, hz):
        assert abs(p - f) <= 5e-4 * p, (printed, hz[: len(printed)])


def test_stepper_takes_the_cli_rk4_steps(root, run_cli):
    m = flexmb.Model.load(root / THREE_BEAM)
    s = m.stepper(solution="nonlinear", method="rk4", dt=1e-3)
    assert "generated" in s.path
    s.step(n=1000)
    assert s.t == pytest.approx(1.0, abs=1e-12)
    code, err, columns, table = run_cli(
        "simulate", root / THREE_BEAM, "--solution", "nonlinear", "--integrator", "rk4",
        "--dt", "1e-3", "--t-end", 1,
    )
    assert code == 0, err
    last = dict(zip(columns, table[-1]))
    shared = [k for k in s.names if k in last]
    assert len(shared) >= 30
    x = dict(zip(s.names, s.state))
    worst = max(abs(x[k] - last[k]) / max(1.0, abs(last[k])) for k in shared)
    print(f"stepper against the CLI's rk4 run: largest difference {worst:.2e}")
    assert worst <= 1e-9, worst
    # The state can be set back: the same steps again give the same state.
    x1 = s.state
    s2 = m.stepper(solution="nonlinear", method="rk4", dt=1e-3)
    s2.step(n=1000)
    assert np.array_equal(s2.state, x1)
    with pytest.raises(ValueError, match="RK4"):
        m.stepper(method="dp45")


def test_an_input_torque_is_a_torquer_of_that_torque(root, run_cli, tmp_path):
    # A constant 30 N m on the maneuver torquer, set from Python, against the model file with
    # a second torquer of 30 N m (a table held at 30) on the same body and axis, run by the CLI.
    m = flexmb.Model.load(root / THREE_BEAM)
    s = m.stepper(solution="nonlinear", method="rk4", dt=1e-3, path="generic", control=False)
    assert s.input_names[0] == "maneuver" and len(s.input_names) == 1 + 6
    s.step({"maneuver": 30.0}, n=500)
    assert s.inputs[0] == 30.0
    extra = (
        '\n[[torquer]]\nname = "extra"\nbody = "beam1"\nat_xi = 0.0\naxis = [0.0, 0.0, 1.0]\n'
        'profile = { kind = "table", t = [0.0, 5.0], value = [30.0, 30.0], interpolation = "hold" }\n'
    )
    text = (root / THREE_BEAM).read_text()
    at = text.index("[[actuator]]")
    two = tmp_path / "two_torquers.toml"
    two.write_text(text[:at] + extra + "\n" + text[at:])
    code, err, columns, table = run_cli(
        "simulate", two, "--solution", "nonlinear", "--integrator", "rk4", "--dt", "1e-3",
        "--t-end", 0.5, "--control", "off", "--path", "generic",
    )
    assert code == 0, err
    last = dict(zip(columns, table[-1]))
    x = dict(zip(s.names, s.state))
    shared = [k for k in s.names if k in last]
    worst = max(abs(x[k] - last[k]) / max(1.0, abs(last[k])) for k in shared)
    assert worst <= 1e-9, worst
    # And the input changed the run: without it the centre beam turns less.
    s0 = m.stepper(solution="nonlinear", method="rk4", dt=1e-3, path="generic", control=False)
    s0.step(n=500)
    k = s.names.index("beam1.theta.3")
    assert s.state[k] - s0.state[k] > 1e-3


@pytest.mark.parametrize("solution", ["nonlinear", "perturbed"])
def test_inputs_step_alike_on_the_generated_and_the_generic_path(root, solution):
    m = flexmb.Model.load(root / THREE_BEAM)
    runs = {}
    for path in ("generated", "generic"):
        for with_inputs in (True, False):
            s = m.stepper(solution=solution, method="rk4", dt=1e-3, path=path)
            assert s.path.startswith(path)
            for k in range(200):
                # A torque and a force on each actuator that change every step, as a loop
                # would set them.
                u = [20.0 * np.sin(0.05 * k)] + [5.0 * np.cos(0.1 * k + j) for j in range(6)]
                s.step(u if with_inputs else None)
            runs[path, with_inputs] = s.state
    effect = {p: runs[p, True] - runs[p, False] for p in ("generated", "generic")}
    q = [i for i, n in enumerate(s.names) if ".q." in n]
    size = np.max(np.abs(effect["generic"][q]))
    assert size > 1e-6, "the forces moved the beams"
    # What the inputs change agrees between the paths to 1e-9 of itself (nonlinear); the
    # perturbed paths' right-hand sides agree to ~1e-10 of the whole and drift apart by ~4e-8
    # over these 200 steps without inputs (tests/generated_perturbed.rs), hence 1e-6 there.
    tol = 1e-9 if solution == "nonlinear" else 1e-6
    worst = np.max(np.abs(effect["generated"] - effect["generic"])) / np.max(np.abs(effect["generic"]))
    assert worst <= tol, worst
