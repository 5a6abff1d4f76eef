"""The example script: an LQR designed in python-control on flexmb's linearization, closed
around flexmb's stepper, damps the maneuver's vibration that the open loop leaves."""

import importlib.util
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "lqr_python_control.py"


def test_the_python_control_lqr_damps_the_three_beam_vibration():
    spec = importlib.util.spec_from_file_location("lqr_python_control", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    open_loop, closed = example.main(t_end=6.0)
    # The torque ends at 4 s: by 6 s the open loop still vibrates, the closed loop much less.
    assert closed[1] < 0.1 * open_loop[1], (open_loop, closed)
    assert closed[0] < open_loop[0]
    assert 0.0 < closed[2] < 1e4
