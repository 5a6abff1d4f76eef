//! `flexmb._flexmb`: the Python package's native module. It wraps the `flexmb` library as the
//! command line uses it: a run asked for here is resolved by `flexmb::request` as `flexmb
//! simulate` resolves its flags, its table is `states.csv`'s (`flexmb::csv::states_table`), a
//! sweep is `flexmb::sweep::Sweep`. Arrays cross as bytes of native-endian `f64` with their
//! shape; `flexmb/__init__.py` turns them into numpy arrays (so the module needs no numpy
//! headers to build).

use flexmb::request::{resolve, Names, PathKind, Request};
use flexmb_runtime::dynamics::{richardson_jacobian, Dynamics};
use flexmb_runtime::first_order::FirstOrder;
use flexmb_runtime::integrate::{FixedStepper, IntegratorKind};
use flexmb_runtime::model::inputs::Inputs;
use flexmb_runtime::model::{edit, FirstOrderForm, Model, ModelError};
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

create_exception!(
    _flexmb,
    FlexmbError,
    PyException,
    "An error of flexmb: the message the command line prints (file, place, fix)."
);
create_exception!(
    _flexmb,
    FlexmbModelError,
    FlexmbError,
    "A model file that does not read or validate: `file`, `line`, `column`, `message`, `fix`."
);
create_exception!(
    _flexmb,
    FlexmbRunError,
    FlexmbError,
    "A run that stopped: `t` (s, None if unknown) and the message, with what flexmb learned \
     about the cause."
);

/// The exception of a model error, with its parts as attributes.
fn model_error(py: Python<'_>, e: &ModelError) -> PyErr {
    let err = FlexmbModelError::new_err(e.to_string());
    let v = err.value(py);
    let _ = v.setattr("file", e.file().display().to_string());
    let (line, column, message, fix) = match e {
        ModelError::Invalid {
            line,
            column,
            message,
            fix,
            ..
        } => (
            Some(*line),
            Some(*column),
            message.clone(),
            Some(fix.clone()),
        ),
        ModelError::Io { message, .. } => (None, None, message.clone(), None),
    };
    let _ = v.setattr("line", line);
    let _ = v.setattr("column", column);
    let _ = v.setattr("message", message);
    let _ = v.setattr("fix", fix);
    err
}

/// The exception of any other error, with its whole chain (as the command line prints it).
fn error(e: anyhow::Error) -> PyErr {
    FlexmbError::new_err(format!("{e:#}"))
}

/// `f64`s as native-endian bytes (numpy's `frombuffer` reads them without a copy).
fn bytes<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let raw: Vec<u8> = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
    PyBytes::new(py, &raw)
}

fn solution_of(name: &str) -> PyResult<SolutionKind> {
    SolutionKind::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "solution=\"{name}\": one of \"zero\", \"perturbed\", \"nonlinear\""
        ))
    })
}

fn form_of(name: Option<&str>) -> PyResult<Option<FirstOrderForm>> {
    name.map(|s| {
        FirstOrderForm::from_name(s).ok_or_else(|| {
            PyValueError::new_err(format!("first_order=\"{s}\": \"paper\" or \"free_joint\""))
        })
    })
    .transpose()
}

fn integrator_of(name: Option<&str>) -> PyResult<Option<IntegratorKind>> {
    name.map(|n| {
        IntegratorKind::from_name(n).ok_or_else(|| {
            PyValueError::new_err(format!(
                "integrator=\"{n}\": one of {}",
                IntegratorKind::ALL.map(|k| k.name()).join(", ")
            ))
        })
    })
    .transpose()
}

fn path_of(name: Option<&str>) -> PyResult<Option<PathKind>> {
    match name {
        None => Ok(None),
        Some("generic") => Ok(Some(PathKind::Generic)),
        Some("generated") => Ok(Some(PathKind::Generated)),
        Some(s) => Err(PyValueError::new_err(format!(
            "path=\"{s}\": \"generic\" or \"generated\" (None: generated where the build has \
             the model's structure)"
        ))),
    }
}

/// A model: its TOML text, where it was read from, and the validated model.
#[pyclass(name = "Model", module = "flexmb._flexmb", frozen)]
struct PyModel {
    text: String,
    source: PathBuf,
    model: Model,
}

impl PyModel {
    fn new(py: Python<'_>, text: String, source: PathBuf) -> PyResult<PyModel> {
        let model = Model::from_str(&text, &source).map_err(|e| model_error(py, &e))?;
        Ok(PyModel {
            text,
            source,
            model,
        })
    }
}

#[pymethods]
impl PyModel {
    /// The model file at `path`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyModel> {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            model_error(
                py,
                &ModelError::Io {
                    file: path.clone(),
                    message: e.to_string(),
                },
            )
        })?;
        PyModel::new(py, text, path)
    }

    /// The model of TOML `text`; `source` names it in messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_toml(py: Python<'_>, text: String, source: &str) -> PyResult<PyModel> {
        PyModel::new(py, text, PathBuf::from(source))
    }

    #[getter]
    fn name(&self) -> &str {
        &self.model.name
    }

    #[getter]
    fn text(&self) -> &str {
        &self.text
    }

    #[getter]
    fn source(&self) -> String {
        self.source.display().to_string()
    }

    /// The bodies' names, in the file's order.
    #[getter]
    fn bodies(&self) -> Vec<String> {
        self.model.bodies.iter().map(|b| b.name.clone()).collect()
    }

    /// The number at `path` (`beam2.length`, `maneuver.profile.amplitude`, ...).
    fn get(&self, path: &str) -> PyResult<f64> {
        let doc: toml::Value =
            toml::from_str(&self.text).map_err(|e| FlexmbError::new_err(e.to_string()))?;
        edit::get(&doc, path)
            .map_err(|e| FlexmbError::new_err(format!("{}: {e}", self.source.display())))
    }

    /// The model with the numbers `edits` (path to value) set: a new model, validated.
    fn with_numbers(&self, py: Python<'_>, edits: Vec<(String, f64)>) -> PyResult<PyModel> {
        let e: Vec<(&str, f64)> = edits.iter().map(|(p, v)| (p.as_str(), *v)).collect();
        let setting = (e.iter())
            .map(|(p, v)| format!("{p} = {v}"))
            .collect::<Vec<_>>()
            .join(", ");
        let text = edit::with_numbers(&self.text, &e).map_err(|e| {
            FlexmbError::new_err(format!("{}: setting {setting}: {e}", self.source.display()))
        })?;
        // The edited text is written anew: its line and column would point into that text, not
        // the file, so the error names the numbers set instead.
        let model = Model::from_str(&text, &self.source).map_err(|err| match &err {
            ModelError::Invalid { message, fix, .. } => {
                let e = FlexmbModelError::new_err(format!(
                    "{}: setting {setting}: {message}\n  fix: {fix}",
                    self.source.display()
                ));
                let v = e.value(py);
                let _ = v.setattr("file", self.source.display().to_string());
                let _ = v.setattr("line", None::<usize>);
                let _ = v.setattr("column", None::<usize>);
                let _ = v.setattr("message", message.clone());
                let _ = v.setattr("fix", fix.clone());
                e
            }
            ModelError::Io { .. } => model_error(py, &err),
        })?;
        Ok(PyModel {
            text,
            source: self.source.clone(),
            model,
        })
    }

    /// What `flexmb check` prints; raises if a solution stops at its first right-hand side.
    fn check(&self, py: Python<'_>) -> PyResult<String> {
        let (report, refused) = py
            .detach(|| flexmb::check::report(&self.text, &self.source))
            .map_err(error)?;
        refused.map_err(|e| FlexmbError::new_err(format!("{report}{e:#}")))?;
        Ok(report)
    }

    /// Runs a solution (see `flexmb.Model.simulate`): a dict of the states table as bytes, its
    /// shape and columns, and the run's path and statistics.
    #[pyo3(signature = (solution = "zero", control = None, integrator = None, rtol = None,
        atol = None, dt = None, t_end = None, first_order = None, path = None,
        torque_scale = None))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        solution: &str,
        control: Option<bool>,
        integrator: Option<&str>,
        rtol: Option<f64>,
        atol: Option<f64>,
        dt: Option<f64>,
        t_end: Option<f64>,
        first_order: Option<&str>,
        path: Option<&str>,
        torque_scale: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let req = Request {
            control,
            integrator: integrator_of(integrator)?,
            rtol,
            atol,
            dt,
            t_end,
            first_order: form_of(first_order)?,
            torque_scale,
            path: path_of(path)?,
            ..Request::new(solution_of(solution)?)
        };
        let model = &self.model;
        let started = Instant::now();
        let (resolved, run) = py
            .detach(|| {
                let resolved = resolve(model, &self.text, &req, Names::Keys)?;
                let run = resolved.run(model);
                anyhow::Ok((resolved, run))
            })
            .map_err(error)?;
        let run = run.map_err(|e| {
            let message = py.detach(|| {
                flexmb::simulate::stop_message(
                    model,
                    &self.source,
                    &resolved,
                    &e,
                    started.elapsed(),
                    None,
                )
            });
            let err = FlexmbRunError::new_err(message);
            let _ = err.value(py).setattr("t", e.t);
            err
        })?;
        let (columns, values) = flexmb::csv::states_table(model, &run);
        let out = PyDict::new(py);
        out.set_item("columns", columns.clone())?;
        out.set_item("rows", run.rows.len())?;
        out.set_item("states", bytes(py, &values))?;
        out.set_item("path", resolved.path_note.clone())?;
        out.set_item("generated", resolved.on_generated())?;
        out.set_item("control", run.control)?;
        out.set_item("integrator", resolved.method.name())?;
        out.set_item("steps", run.stats.steps)?;
        out.set_item("rejected", run.stats.rejected)?;
        out.set_item("rhs_evals", run.stats.rhs_evals)?;
        out.set_item("max_error_estimate", run.stats.max_error_estimate)?;
        out.set_item("wall_s", run.wall.as_secs_f64())?;
        Ok(out)
    }

    /// Which path steps solution `solution` of this model by default, and why.
    #[pyo3(signature = (solution = "nonlinear", first_order = None))]
    fn path_for(&self, solution: &str, first_order: Option<&str>) -> PyResult<String> {
        let req = Request {
            first_order: form_of(first_order)?,
            ..Request::new(solution_of(solution)?)
        };
        Ok(resolve(&self.model, &self.text, &req, Names::Keys)
            .map_err(error)?
            .path_note)
    }

    /// The open-loop first-order system (78) `x1' = A x1 + B u + d` of form `first_order`
    /// along the zero-order trajectory at `times`: per time the bytes of `A`, `B` and `d`
    /// (row-major), with `n` and `m` and the state names.
    #[pyo3(signature = (times, first_order = None))]
    fn linearize<'py>(
        &self,
        py: Python<'py>,
        times: Vec<f64>,
        first_order: Option<&str>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let form = form_of(first_order)?.unwrap_or(self.model.simulation.first_order);
        if let Some(t) = times.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
            return Err(PyValueError::new_err(format!(
                "times: {t} is not a time of the run (finite, >= 0)"
            )));
        }
        if times.windows(2).any(|w| w[1] < w[0]) {
            return Err(PyValueError::new_err(
                "times: they must not decrease (the zero-order trajectory is integrated through them)",
            ));
        }
        let mut fo = FirstOrder::new(&self.model, form);
        let model = &self.model;
        let systems = py
            .detach(|| flexmb_runtime::control::lqr::open_loop_along(&mut fo, model, &times))
            .map_err(|e| FlexmbError::new_err(format!("{}: {e}", self.source.display())))?;
        let n = fo.dim() - fo.n0();
        let names: Vec<String> = (0..n)
            .map(|i| {
                fo.state_name(fo.n0() + i)
                    .trim_end_matches(" (first order)")
                    .to_string()
            })
            .collect();
        let out = PyDict::new(py);
        let m = systems.first().map_or(0, |s| s.b.ncols());
        let (mut a, mut b, mut d) = (Vec::new(), Vec::new(), Vec::new());
        for s in &systems {
            a.extend(s.a.transpose().iter().copied());
            b.extend(s.b.transpose().iter().copied());
            d.extend(s.d.iter().copied());
        }
        out.set_item("n", n)?;
        out.set_item("m", m)?;
        out.set_item("a", bytes(py, &a))?;
        out.set_item("b", bytes(py, &b))?;
        out.set_item("d", bytes(py, &d))?;
        out.set_item("states", names)?;
        Ok(out)
    }

    /// The Jacobian `df/dx` of solution `solution`'s right-hand side at `(t, x)` (`x`: the
    /// initial state if None), row-major bytes, with its dimension, the state names and how it
    /// was formed.
    #[pyo3(signature = (t = 0.0, x = None, solution = "nonlinear", control = None,
        first_order = None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: Option<Vec<f64>>,
        solution: &str,
        control: Option<bool>,
        first_order: Option<&str>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let opts = Options {
            control,
            first_order: form_of(first_order)?,
            ..Options::default()
        };
        let kind = solution_of(solution)?;
        let mut sol = Solution::try_new(&self.model, kind, &opts)
            .map_err(|e| FlexmbError::new_err(format!("{}: {e}", self.source.display())))?;
        let n = sol.dynamics.dim();
        let x = x.unwrap_or_else(|| sol.x0.as_slice().to_vec());
        if x.len() != n {
            return Err(PyValueError::new_err(format!(
                "x has {} entries; the {solution} state has {n}",
                x.len()
            )));
        }
        let mut jac = vec![0.0; n * n];
        let d = sol.dynamics.as_mut();
        // With the interpreter held: a solution's `dyn Dynamics` is not `Send`.
        let how = (|| -> Result<String, flexmb_runtime::dynamics::DynamicsError> {
            d.begin_segment(t, t);
            if d.jacobian(t, &x, &mut jac)? {
                Ok(format!("{:?}", d.jacobian_kind()))
            } else {
                jac = richardson_jacobian(d, t, &x, 1e-5)?;
                Ok("Richardson finite differences".to_string())
            }
        })()
        .map_err(|e| FlexmbError::new_err(format!("{}: {e}", self.source.display())))?;
        let names: Vec<String> = (0..n).map(|i| d.state_name(i)).collect();
        let out = PyDict::new(py);
        out.set_item("n", n)?;
        out.set_item("jacobian", bytes(py, &jac))?;
        out.set_item("states", names)?;
        out.set_item("how", how)?;
        Ok(out)
    }

    /// A fixed-step stepper of solution `solution` (see `flexmb.Model.stepper`).
    #[pyo3(signature = (solution = "nonlinear", method = "rk4", dt = 1e-3, control = None,
        first_order = None, path = None))]
    fn stepper(
        &self,
        solution: &str,
        method: &str,
        dt: f64,
        control: Option<bool>,
        first_order: Option<&str>,
        path: Option<&str>,
    ) -> PyResult<PyStepper> {
        let method = integrator_of(Some(method))?.expect("given");
        if method != IntegratorKind::Rk4 {
            return Err(PyValueError::new_err(format!(
                "method=\"{}\": the stepper is fixed-step RK4 (\"rk4\"), the steps of \
                 `flexmb simulate --integrator rk4`",
                method.name()
            )));
        }
        let req = Request {
            control,
            first_order: form_of(first_order)?,
            path: path_of(path)?,
            ..Request::new(solution_of(solution)?)
        };
        // With inputs that `step` sets: the solution adds them to the model file's.
        let flexmb::request::Stepping {
            resolved,
            stepper,
            inputs,
            ..
        } = flexmb::request::rk4_stepper(&self.model, &self.text, &req, dt, Names::Keys)
            .map_err(error)?;
        let model = &self.model;
        let names = (0..stepper.system().dim())
            .map(|i| stepper.system().state_name(i))
            .collect();
        // The zero-order solution has no elastic motion for the actuators to act on.
        let actuators = if resolved.kind == SolutionKind::Zero {
            &[][..]
        } else {
            &model.actuators[..]
        };
        let input_names = (model.torquers.iter().map(|t| t.name.clone()))
            .chain(actuators.iter().map(|a| a.name.clone()))
            .collect();
        Ok(PyStepper {
            stepper,
            k: 0,
            names,
            path: resolved.path_note.clone(),
            source: self.source.clone(),
            inputs,
            input_names,
        })
    }
}

/// A solution stepped `dt` at a time by RK4 (`FixedStepper`, the FMU's stepper too), its
/// state and inputs in Python's hands between steps.
#[pyclass(name = "Stepper", module = "flexmb._flexmb", unsendable)]
struct PyStepper {
    stepper: FixedStepper,
    /// Steps taken: the time is `k dt` (no sum of steps drifts).
    k: u64,
    names: Vec<String>,
    path: String,
    source: PathBuf,
    /// The input torques and forces the solution adds to the model file's.
    inputs: Arc<Inputs>,
    /// The torquers' names, then the actuators'.
    input_names: Vec<String>,
}

#[pymethods]
impl PyStepper {
    /// Sets the inputs (`inputs`: one value per name of `input_names`, the torquers' torques
    /// in N m then the actuators' forces in N, added to the model file's; held until set
    /// again), then takes `n` steps; raises `RunError` if one fails (the state is then that
    /// before the failed step).
    #[pyo3(signature = (inputs = None, n = 1))]
    fn step(&mut self, py: Python<'_>, inputs: Option<Vec<f64>>, n: u64) -> PyResult<()> {
        if let Some(u) = inputs {
            if u.len() != self.input_names.len() {
                return Err(PyValueError::new_err(format!(
                    "inputs has {} values; the stepper takes {} ({})",
                    u.len(),
                    self.input_names.len(),
                    self.input_names.join(", ")
                )));
            }
            if let Some(v) = u.iter().find(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!("inputs: {v} is not finite")));
            }
            for (i, v) in u.iter().enumerate() {
                self.inputs.set(i, *v);
            }
        }
        let dt = self.stepper.dt();
        for i in 0..n {
            if i % 1000 == 999 {
                py.check_signals()?;
            }
            let (x, t) = (self.stepper.state().to_vec(), self.stepper.t());
            if let Err(e) = self.stepper.advance_to((self.k + 1) as f64 * dt) {
                // Back to the state before the failed step.
                self.stepper.restore(&x, t);
                let err = FlexmbRunError::new_err(format!(
                    "the rk4 stepper of {} stopped: {e}",
                    self.source.display()
                ));
                let _ = err.value(py).setattr("t", e.time());
                return Err(err);
            }
            self.k += 1;
        }
        Ok(())
    }

    /// The state (see `names`).
    #[getter]
    fn get_state(&self) -> Vec<f64> {
        self.stepper.state().to_vec()
    }

    /// Sets the state (as many entries as `names`).
    #[setter]
    fn set_state(&mut self, x: Vec<f64>) -> PyResult<()> {
        let n = self.stepper.state().len();
        if x.len() != n {
            return Err(PyValueError::new_err(format!(
                "the state has {n} entries, not {}",
                x.len()
            )));
        }
        self.stepper.set_state(&x);
        Ok(())
    }

    /// The time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.k as f64 * self.stepper.dt()
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.stepper.dt()
    }

    /// The state's names.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// Which path steps it, and why.
    #[getter]
    fn path(&self) -> &str {
        &self.path
    }

    /// The inputs' names: the torquers', then the actuators'.
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.input_names.clone()
    }

    /// How many of the inputs are torquers' torques (the first ones).
    #[getter]
    fn n_torques(&self) -> usize {
        self.inputs.n_torques()
    }

    /// The inputs now set.
    #[getter]
    fn inputs(&self) -> Vec<f64> {
        (0..self.input_names.len())
            .map(|i| self.inputs.get(i))
            .collect()
    }
}

/// A sweep (`flexmb sweep`'s spec over a model file); run `i` depends on `i` and the seed
/// alone, so its runs can be spread over threads, processes or machines.
#[pyclass(name = "Sweep", module = "flexmb._flexmb", frozen)]
struct PySweep {
    sweep: flexmb::sweep::Sweep,
}

#[pymethods]
impl PySweep {
    /// The sweep of spec text `spec` (named `spec_source` in messages) over model text `model`
    /// (named `model_source`).
    #[new]
    fn new(model: &str, model_source: &str, spec: &str, spec_source: &str) -> PyResult<PySweep> {
        let sweep = flexmb::sweep::Sweep::from_texts(
            model,
            Path::new(model_source),
            spec,
            Path::new(spec_source),
        )
        .map_err(error)?;
        Ok(PySweep { sweep })
    }

    #[getter]
    fn runs(&self) -> usize {
        self.sweep.runs()
    }

    /// The columns of summary.csv.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.sweep.header()
    }

    /// The varied paths.
    #[getter]
    fn paths(&self) -> Vec<String> {
        self.sweep.paths().into_iter().map(String::from).collect()
    }

    /// The numbers of run `i`.
    fn draws(&self, i: usize) -> Vec<f64> {
        self.sweep.draws(i)
    }

    /// The model file of run `i` (its numbers set).
    fn run_text(&self, i: usize) -> PyResult<String> {
        self.sweep.run_text(i).map_err(FlexmbError::new_err)
    }

    /// Run `i`: `(values, status, path, metrics)`, the metrics in summary.csv's order after
    /// `path` (`t_stop`, `elastic_energy`, per body three angles, `max_abs_q`,
    /// `max_tip_deflection`, then `wall_s`).
    fn run(&self, py: Python<'_>, i: usize) -> RowTuple {
        py.detach(|| self.row(i))
    }

    /// Runs `indices` on all cores (rayon), as `flexmb sweep` does; the rows in their order.
    fn run_many(&self, py: Python<'_>, indices: Vec<usize>) -> Vec<RowTuple> {
        use rayon::prelude::*;
        py.detach(|| indices.par_iter().map(|&i| self.row(i)).collect())
    }
}

/// A row of summary.csv as Python takes it: `(values, status, path, metrics)`.
type RowTuple = (Vec<f64>, String, String, Vec<f64>);

impl PySweep {
    fn row(&self, i: usize) -> RowTuple {
        let row = self.sweep.run(i, None);
        let metrics = row.metrics(self.sweep.model().bodies.len());
        (
            row.values,
            row.outcome.status(),
            row.outcome.path.to_string(),
            metrics,
        )
    }
}

/// The native module.
#[pymodule]
fn _flexmb(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_class::<PyStepper>()?;
    m.add_class::<PySweep>()?;
    m.add("FlexmbError", m.py().get_type::<FlexmbError>())?;
    m.add("ModelError", m.py().get_type::<FlexmbModelError>())?;
    m.add("RunError", m.py().get_type::<FlexmbRunError>())?;
    m.add("GENERATED_MODELS", {
        let mut names: Vec<&str> = flexmb::generated::NONLINEAR
            .iter()
            .map(|f| f.name())
            .collect();
        names.sort();
        names
    })?;
    Ok(())
}
