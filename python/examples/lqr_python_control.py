#!/usr/bin/env python3
"""The three-beam maneuver with an LQR designed in python-control on flexmb's linearization,
the loop closed in Python around flexmb's stepper.

1. flexmb linearizes the first-order system (78) along the zero-order maneuver: A(t), B(t)
   (paper form, eq. 59) at the design times.
2. python-control designs an LQR on its elastic part (the q and p of the three beams) at each
   design time: u = -K(t) x_e, u the six actuators' forces, K held between design times.
3. flexmb steps the perturbed solution (generated code, RK4 at 1 ms) with the model's own
   feedback off; each step Python reads the state, computes the forces and sets them as the
   actuators' inputs.

Prints the largest elastic deflection and the elastic coordinates' RMS at the end, open loop and
closed loop.

    pip install './python[test]'      # flexmb, and python-control for this example
    python python/examples/lqr_python_control.py [--t-end 10]
"""

import argparse
from pathlib import Path

import control
import numpy as np

import flexmb

MODEL = Path(__file__).resolve().parents[2] / "models" / "three_beam.toml"


def design(model, times, q_weight=1e4, r_weight=1e-2):
    """The LQR gains of the elastic part of (78) at `times`, and the indices of that part."""
    lin = model.linearize(times, first_order="paper")
    e = [i for i, n in enumerate(lin.states) if ".q." in n or ".p." in n]
    nq = len(e) // 2
    Q = np.diag([q_weight] * nq + [1.0] * nq)
    R = r_weight * np.eye(lin.b.shape[2])
    gains = []
    for a, b in zip(lin.a, lin.b):
        K, _, poles = control.lqr(a[np.ix_(e, e)], b[e], Q, R)
        assert np.max(poles.real) < 0, "the design is not stable"
        gains.append(np.asarray(K))
    return gains, e, lin.states


def run(model, t_end, gains=None, design_times=None, elastic=None, dt=1e-3):
    """The perturbed solution stepped to `t_end`; with `gains`, the LQR in the loop. Returns
    the largest |q| over the run, the RMS of the q at the end and the largest force (N)."""
    s = model.stepper(solution="perturbed", method="rk4", dt=dt, control=False)
    names = s.names
    n1 = sum(1 for n in names if n.endswith("(first order)"))
    n0 = len(names) - n1
    # The first-order state x1 follows the zero-order state, in the order of `linearize`.
    q = [n0 + i for i in elastic[: len(elastic) // 2]]
    largest, force = 0.0, 0.0
    steps = int(round(t_end / dt))
    for k in range(steps):
        if gains is not None:
            j = np.searchsorted(design_times, s.t, side="right") - 1
            x_e = s.state[[n0 + i for i in elastic]]
            u = -gains[j] @ x_e
            force = max(force, float(np.max(np.abs(u))))
            s.step([0.0] * s.n_torques + list(u))
        else:
            s.step()
        largest = max(largest, float(np.max(np.abs(s.state[q]))))
    return largest, float(np.sqrt(np.mean(s.state[q] ** 2))), force


def main(t_end=10.0):
    model = flexmb.Model.load(MODEL)
    design_times = np.arange(0.0, t_end, 1.0)
    gains, elastic, states = design(model, design_times)
    open_loop = run(model, t_end, elastic=elastic)
    closed = run(model, t_end, gains, design_times, elastic)
    print(f"three-beam maneuver, perturbed solution, {t_end:g} s, RK4 at 1 ms")
    print(f"LQR on the elastic part of (78), {len(design_times)} designs, |K| up to "
          f"{max(np.max(np.abs(K)) for K in gains):.3g} N per unit state")
    print(f"{'':12s} {'largest |q| (m)':>16s} {'RMS q at the end (m)':>22s} {'largest force (N)':>18s}")
    print(f"{'open loop':12s} {open_loop[0]:16.4e} {open_loop[1]:22.4e} {0.0:18.3g}")
    print(f"{'LQR':12s} {closed[0]:16.4e} {closed[1]:22.4e} {closed[2]:18.3g}")
    return open_loop, closed


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=10.0)
    main(ap.parse_args().t_end)
