"""flexmb: maneuvering and control of flexible multibody systems, from Python.

The package runs the same code as the ``flexmb`` command line: a model file (TOML), edited by
path (``beam2.length``), run in any solution (``zero``, ``perturbed``, ``nonlinear``) on the
generated path where the build generated the model's structure and on the generic path
otherwise; results come back as numpy arrays under the names of ``states.csv``.

>>> import flexmb
>>> m = flexmb.Model.load("models/three_beam.toml")
>>> m.set("beam2.length", 9.5)
>>> r = m.simulate(solution="perturbed", t_end=1.0)
>>> r["beam2.tip.y"][-1]  # doctest: +SKIP
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence

import numpy as np

from . import _flexmb
from ._flexmb import FlexmbError, ModelError, RunError

__all__ = [
    "Model",
    "Result",
    "Stepper",
    "Linearization",
    "Sweep",
    "SweepResult",
    "sweep",
    "FlexmbError",
    "ModelError",
    "RunError",
    "GENERATED_MODELS",
]

#: The models whose structure this build generated code for (each serves every model file of
#: its structure, whatever its numbers).
GENERATED_MODELS: List[str] = list(_flexmb.GENERATED_MODELS)


def _array(raw: bytes, shape: Sequence[int]) -> np.ndarray:
    return np.frombuffer(raw, dtype=np.float64).reshape(shape).copy()


class Result:
    """One run: the table of ``states.csv`` as arrays.

    ``t`` (s) and ``states`` (one row per output time, one column per name of ``columns``,
    ``t`` included as the first); ``r["beam2.tip.y"]`` is one column. ``path`` says which
    implementation stepped the run and why; ``stats`` holds the integrator's counts.
    """

    def __init__(self, raw: Dict[str, Any]):
        self.columns: List[str] = list(raw["columns"])
        self.states: np.ndarray = _array(raw["states"], (raw["rows"], len(self.columns)))
        self.t: np.ndarray = self.states[:, 0]
        self.path: str = raw["path"]
        self.generated: bool = raw["generated"]
        self.control: bool = raw["control"]
        self.stats: Dict[str, Any] = {
            k: raw[k]
            for k in ("integrator", "steps", "rejected", "rhs_evals", "max_error_estimate", "wall_s")
        }
        self._index = {c: i for i, c in enumerate(self.columns)}

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.states[:, self._index[column]]
        except KeyError:
            raise KeyError(
                f"no column {column!r}; the columns are those of states.csv: "
                + ", ".join(self.columns[:8])
                + ", ..."
            ) from None

    def __contains__(self, column: str) -> bool:
        return column in self._index

    def to_pandas(self):
        """The table as a pandas DataFrame (pandas must be installed)."""
        import pandas as pd

        return pd.DataFrame(self.states, columns=self.columns)

    def __repr__(self) -> str:
        return (
            f"<flexmb.Result {self.states.shape[0]} rows x {len(self.columns)} columns, "
            f"t in [{self.t[0]:g}, {self.t[-1]:g}] s, path {self.path.split(' ')[0]}>"
        )


@dataclass
class Linearization:
    """The open-loop first-order system (78), ``x1' = A(t) x1 + B(t) u + d(t)``, at ``times``.

    ``a`` is ``(len(times), n, n)``, ``b`` ``(len(times), n, m)`` (``u``: the actuator force
    amplitudes, N), ``d`` ``(len(times), n)``; ``states`` names the ``n`` first-order states.
    """

    times: np.ndarray
    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    states: List[str]
    first_order: str


class Stepper:
    """A solution stepped ``dt`` at a time by RK4 (the steps of ``flexmb simulate --integrator
    rk4``; the FMU's stepper), for loops closed in Python. ``state`` (named by ``names``) can be
    read and set between steps, and ``inputs`` (named by ``input_names``) set at each."""

    def __init__(self, native):
        self._s = native

    def step(self, inputs=None, n: int = 1) -> np.ndarray:
        """Sets the inputs, then takes ``n`` steps; returns the new state.

        ``inputs``: ``{name: value}`` for some of ``input_names`` (the others keep their
        values), or one value per name in that order: the torquers' torques (N m), then the
        actuators' forces (N), added to what the model file applies and held until set again.
        ``None`` keeps them. Raises ``RunError`` if a step fails."""
        if isinstance(inputs, (int, float)):
            raise TypeError("step(inputs=None, n=1): give the number of steps as n=")
        if inputs is None:
            u = None
        elif isinstance(inputs, dict):
            u = list(self._s.inputs)
            names = self.input_names
            for k, v in inputs.items():
                if k not in names:
                    raise KeyError(f"no input {k!r}; the inputs are {', '.join(names)}")
                u[names.index(k)] = float(v)
        else:
            u = [float(v) for v in np.asarray(inputs, dtype=float).ravel()]
        self._s.step(u, n)
        return self.state

    @property
    def input_names(self) -> List[str]:
        """The torquers' names, then the actuators'."""
        return list(self._s.input_names)

    @property
    def n_torques(self) -> int:
        """How many of ``input_names`` are torquers (the first ones; the actuators follow)."""
        return self._s.n_torques

    @property
    def inputs(self) -> np.ndarray:
        return np.asarray(self._s.inputs)

    @property
    def state(self) -> np.ndarray:
        return np.asarray(self._s.state)

    @state.setter
    def state(self, x) -> None:
        self._s.state = [float(v) for v in np.asarray(x, dtype=float).ravel()]

    @property
    def t(self) -> float:
        return self._s.t

    @property
    def dt(self) -> float:
        return self._s.dt

    @property
    def names(self) -> List[str]:
        return list(self._s.names)

    @property
    def path(self) -> str:
        return self._s.path

    def __repr__(self) -> str:
        return f"<flexmb.Stepper t={self.t:g} s, dt={self.dt:g} s, {len(self.names)} states>"


class Model:
    """A model file: load it, edit its numbers by path, check it, run it, linearize it.

    The path of a number is its TOML path with a named table's name in place of its array
    index: ``beam2.length`` (the ``[[body]]`` named ``beam2``), ``maneuver.profile.amplitude``
    (the ``[[torquer]]`` named ``maneuver``), ``control.gain``, ``simulation.t_end``,
    ``beam3.initial.theta[2]``.
    """

    def __init__(self, native):
        self._m = native

    @staticmethod
    def load(path: os.PathLike | str) -> "Model":
        """The model file at ``path``; raises ``ModelError`` with the file, place and fix."""
        return Model(_flexmb.Model.load(os.fspath(path)))

    @staticmethod
    def from_toml(text: str, source: str = "<string>") -> "Model":
        """The model of TOML ``text``; ``source`` names it in messages."""
        return Model(_flexmb.Model.from_toml(text, source))

    @property
    def name(self) -> str:
        return self._m.name

    @property
    def text(self) -> str:
        """The model's TOML text (with the numbers set so far)."""
        return self._m.text

    @property
    def source(self) -> str:
        return self._m.source

    @property
    def bodies(self) -> List[str]:
        return list(self._m.bodies)

    def get(self, path: str) -> float:
        """The number at ``path``."""
        return self._m.get(path)

    def set(self, path: str, value: float) -> "Model":
        """Sets the number at ``path`` (validated: a value the model refuses raises
        ``ModelError`` and leaves the model as it was). Returns the model."""
        self._m = self._m.with_numbers([(path, float(value))])
        return self

    def with_numbers(self, numbers: Dict[str, float]) -> "Model":
        """A copy with the numbers ``{path: value}`` set."""
        return Model(self._m.with_numbers([(p, float(v)) for p, v in numbers.items()]))

    def check(self) -> str:
        """What ``flexmb check`` prints (bodies, frequencies, modes, feedback stability,
        warnings, generated code); raises ``FlexmbError`` if a solution stops at its first
        right-hand side."""
        return self._m.check()

    def path_for(self, solution: str = "nonlinear", first_order: Optional[str] = None) -> str:
        """Which implementation runs ``solution`` of this model by default, and why."""
        return self._m.path_for(solution, first_order)

    def simulate(
        self,
        solution: str = "zero",
        control: Optional[bool] = None,
        integrator: Optional[str] = None,
        rtol: Optional[float] = None,
        atol: Optional[float] = None,
        dt: Optional[float] = None,
        t_end: Optional[float] = None,
        first_order: Optional[str] = None,
        path: Optional[str] = None,
        torque_scale: Optional[float] = None,
    ) -> Result:
        """Runs ``solution`` (``zero``, ``perturbed``, ``nonlinear``) as ``flexmb simulate``
        does with the same settings (``None``: the model file's): ``control`` on or off,
        ``integrator`` (rk4, dp45, dop853, trbdf2, esdirk4, etdrk4) with ``rtol``/``atol`` or
        ``dt``, ``t_end``, ``first_order`` (``paper`` or ``free_joint``), ``path``
        (``generic``, ``generated``; ``None``: generated where the build has the structure).
        Raises ``RunError`` (with ``t``) when the run stops."""
        return Result(
            self._m.simulate(
                solution,
                control,
                integrator,
                rtol,
                atol,
                dt,
                t_end,
                first_order,
                path,
                torque_scale,
            )
        )

    def linearize(self, times: Iterable[float], first_order: Optional[str] = None) -> Linearization:
        """The open-loop first-order system ``A(t)``, ``B(t)``, ``d(t)`` of form
        ``first_order`` (``paper``, eq. 59, or ``free_joint``; ``None``: the model file's)
        along the zero-order maneuver at ``times`` (s, not decreasing; a switch time given
        twice yields the system before and after it)."""
        times = np.asarray(list(times), dtype=float)
        raw = self._m.linearize([float(t) for t in times], first_order)
        n, m, k = raw["n"], raw["m"], len(times)
        return Linearization(
            times=times,
            a=_array(raw["a"], (k, n, n)),
            b=_array(raw["b"], (k, n, m)),
            d=_array(raw["d"], (k, n)),
            states=list(raw["states"]),
            first_order=first_order or "model",
        )

    def jacobian(
        self,
        t: float = 0.0,
        x: Optional[Sequence[float]] = None,
        solution: str = "nonlinear",
        control: Optional[bool] = None,
        first_order: Optional[str] = None,
    ):
        """The Jacobian ``df/dx`` of ``solution``'s right-hand side at ``(t, x)`` (``x``: the
        initial state if None): ``(J, names)``. For the nonlinear solution this is the exact
        linearization of the nonlinear model (forward-mode dual numbers)."""
        raw = self._m.jacobian(
            float(t), None if x is None else [float(v) for v in x], solution, control, first_order
        )
        n = raw["n"]
        return _array(raw["jacobian"], (n, n)), list(raw["states"])

    def stepper(
        self,
        solution: str = "nonlinear",
        method: str = "rk4",
        dt: float = 1e-3,
        control: Optional[bool] = None,
        first_order: Optional[str] = None,
        path: Optional[str] = None,
    ) -> Stepper:
        """A fixed-step stepper of ``solution`` (see ``Stepper``)."""
        return Stepper(self._m.stepper(solution, method, float(dt), control, first_order, path))

    def __repr__(self) -> str:
        return f"<flexmb.Model {self.name!r} from {self.source}, {len(self.bodies)} bodies>"


class SweepResult:
    """The table of ``summary.csv``: ``columns``, the numeric ``table`` (``run``, the varied
    numbers and the metrics; ``status`` and ``path`` are NaN there), and ``status`` and
    ``path`` as lists of strings. ``r["beam2.max_tip_deflection"]`` is one column."""

    def __init__(self, columns: List[str], rows: List[tuple]):
        self.columns = list(columns)
        self.status: List[str] = [r[1] for r in rows]
        self.path: List[str] = [r[2] for r in rows]
        table = np.full((len(rows), len(self.columns)), np.nan)
        n_values = self.columns.index("status") - 1
        for i, (values, _, _, metrics) in enumerate(rows):
            table[i, 0] = i
            table[i, 1 : 1 + n_values] = values
            table[i, 3 + n_values :] = metrics
        self.table = table
        self._index = {c: i for i, c in enumerate(self.columns)}

    def __getitem__(self, column: str):
        if column == "status":
            return self.status
        if column == "path":
            return self.path
        return self.table[:, self._index[column]]

    def __len__(self) -> int:
        return len(self.status)

    def to_pandas(self):
        import pandas as pd

        df = pd.DataFrame(self.table, columns=self.columns)
        df["run"] = df["run"].astype(int)
        df["status"] = self.status
        df["path"] = self.path
        return df


class Sweep:
    """``flexmb sweep``'s spec over a model: ``runs``, ``columns``, ``draws(i)``, ``run(i)``.
    Run ``i`` depends on ``i`` and the seed alone, so the runs may go anywhere."""

    def __init__(self, model: Model | os.PathLike | str, spec: os.PathLike | str | Dict[str, Any]):
        if not isinstance(model, Model):
            model = Model.load(model)
        if isinstance(spec, dict):
            spec_text, spec_source = _toml_of(spec), "<spec>"
        else:
            with open(spec) as f:
                spec_text, spec_source = f.read(), os.fspath(spec)
        self.model_text, self.model_source = model.text, model.source
        self.spec_text, self.spec_source = spec_text, spec_source
        self._s = _flexmb.Sweep(model.text, model.source, spec_text, spec_source)

    def __reduce__(self):
        # Pickled as its texts: a worker process rebuilds it (Dask, Ray, multiprocessing).
        return (_sweep_of_texts, (self.model_text, self.model_source, self.spec_text, self.spec_source))

    @property
    def runs(self) -> int:
        return self._s.runs

    @property
    def columns(self) -> List[str]:
        return list(self._s.columns)

    @property
    def paths(self) -> List[str]:
        return list(self._s.paths)

    def draws(self, i: int) -> List[float]:
        return list(self._s.draws(i))

    def run(self, i: int) -> tuple:
        """Run ``i``: ``(values, status, path, metrics)``."""
        return self._s.run(i)

    def run_many(self, indices: Sequence[int]) -> List[tuple]:
        """Runs ``indices`` on all cores of this process."""
        return self._s.run_many(list(indices))


def _sweep_of_texts(model_text, model_source, spec_text, spec_source) -> Sweep:
    s = Sweep.__new__(Sweep)
    s.model_text, s.model_source = model_text, model_source
    s.spec_text, s.spec_source = spec_text, spec_source
    s._s = _flexmb.Sweep(model_text, model_source, spec_text, spec_source)
    return s


def _run_chunk(sweep: Sweep, indices: List[int]) -> List[tuple]:
    return sweep.run_many(indices)


def sweep(
    model: Model | os.PathLike | str,
    spec: os.PathLike | str | Dict[str, Any],
    client=None,
    chunk: Optional[int] = None,
) -> SweepResult:
    """Runs a sweep (``flexmb sweep``'s spec file, or the same keys as a dict) and returns its
    ``summary.csv`` table as arrays.

    Without ``client`` the runs go on all cores of this machine. With a ``dask.distributed``
    ``Client`` (or anything with its ``submit``/``gather``, a Ray-backed executor included) the
    runs go in chunks of ``chunk`` runs (default: runs / (4 x workers)) to its workers; run ``i``
    draws from stream ``i`` of the seed, so the table is the same wherever it ran."""
    sw = Sweep(model, spec)
    indices = list(range(sw.runs))
    if client is None:
        rows = sw.run_many(indices)
    else:
        workers = max(1, len(getattr(client, "nthreads", lambda: {1: 1})()))
        size = chunk or max(1, sw.runs // (4 * workers))
        chunks = [indices[k : k + size] for k in range(0, len(indices), size)]
        futures = [client.submit(_run_chunk, sw, c, pure=False) for c in chunks]
        rows = [row for part in client.gather(futures) for row in part]
    return SweepResult(sw.columns, rows)


def _toml_of(spec: Dict[str, Any]) -> str:
    """A sweep spec dict as TOML (scalars, lists, inline tables and ``vary`` as ``[[vary]]``)."""

    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(float(v)) if isinstance(v, float) else str(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(f"sweep spec: {v!r} is not a TOML value")

    lines = [f"{k} = {value(v)}" for k, v in spec.items() if k != "vary"]
    for v in spec.get("vary", []):
        lines.append("[[vary]]")
        lines.extend(f"{k} = {value(x)}" for k, x in v.items())
    return "\n".join(lines) + "\n"
