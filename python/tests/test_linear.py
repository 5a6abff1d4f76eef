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
    s.step(1000)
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
    assert worst <= 1e-9, worst
    # The state can be set back: the same steps again give the same state.
    x1 = s.state
    s2 = m.stepper(solution="nonlinear", method="rk4", dt=1e-3)
    s2.step(1000)
    assert np.array_equal(s2.state, x1)
    with pytest.raises(ValueError, match="fixed-step"):
        m.stepper(method="dp45")
