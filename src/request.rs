//! What one run asks for (the solution, the control setting, the integrator and its settings,
//! the end time, the first-order form, the path) and what that resolves to against a model:
//! the integrator's settings, the output grid, the options and the generated code that steps
//! it. `flexmb simulate`, `flexmb sweep` and the Python package resolve their runs here, so a
//! run asked for in any of them is the same run.

use crate::progress::Progress;
use crate::run::{Run, Sample, Stop, SAMPLE_STEP};
use anyhow::{bail, Result};
use flexmb_runtime::first_order::{FirstOrder, Totals};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{ControlLaw, FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::output::snapshots_of_row;
use flexmb_runtime::solution::{self, Options, SolutionKind};
use std::time::Instant;

/// Which implementation steps a run.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PathKind {
    /// The run-time sized reference implementation in flexmb-runtime.
    Generic,
    /// The code generated at build time for a model of the same structure (an error if there
    /// is none).
    Generated,
}

/// How the settings are named in messages: as the command line's flags (`--rtol`) or as the
/// keys of a sweep file and the Python package's keywords (`rtol`).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Names {
    Flags,
    Keys,
}

impl Names {
    /// The name of setting `key` (given with underscores: `t_end`).
    pub fn of(self, key: &str) -> String {
        match self {
            Names::Flags => format!("--{}", key.replace('_', "-")),
            Names::Keys => key.to_string(),
        }
    }

    /// Setting `key` given the word `value`: `--path generic`, or `path="generic"`.
    pub fn set(self, key: &str, value: &str) -> String {
        match self {
            Names::Flags => format!("{} {value}", self.of(key)),
            Names::Keys => format!("{key}=\"{value}\""),
        }
    }
}

/// One run's request; `None` takes the model file's value (its `[simulation]`, `[control]`).
#[derive(Clone, Debug)]
pub struct Request {
    pub solution: SolutionKind,
    pub control: Option<bool>,
    pub integrator: Option<IntegratorKind>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    pub dt: Option<f64>,
    pub t_end: Option<f64>,
    /// ETDRK4's steps between two refreshes of its linear part (`None`: once, at t = 0).
    pub relinearize: Option<i64>,
    pub first_order: Option<FirstOrderForm>,
    /// Multiplies the maneuver torque of every torquer (default 1).
    pub torque_scale: Option<f64>,
    /// `None`: the generated code where this build has the model's structure, else the generic
    /// path.
    pub path: Option<PathKind>,
}

impl Request {
    /// Solution `kind` with every other setting the model file's.
    pub fn new(kind: SolutionKind) -> Request {
        Request {
            solution: kind,
            control: None,
            integrator: None,
            rtol: None,
            atol: None,
            dt: None,
            t_end: None,
            relinearize: None,
            first_order: None,
            torque_scale: None,
            path: None,
        }
    }
}

/// A request resolved against a model: what [`Resolved::run`] integrates.
#[derive(Clone, Debug)]
pub struct Resolved {
    pub kind: SolutionKind,
    pub method: IntegratorKind,
    pub settings: Settings,
    pub t_end: f64,
    /// Every time sampled: the output grid, refined for elastic solutions
    /// ([`refine`]), and the indices of the output grid in it (the rows of
    /// `states.csv`).
    pub grid: Vec<f64>,
    pub rows: Vec<usize>,
    pub control: bool,
    pub first_order: Option<FirstOrderForm>,
    pub torque_scale: f64,
    /// The model text the generated code takes its numbers from, when it steps the run.
    pub generated: Option<String>,
    /// Which path steps the run and why: `generated (the code built from ...)` or `generic
    /// (...)`.
    pub path_note: String,
}

/// The setting `key` of `value`, if it is a positive finite number.
fn positive(names: Names, key: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x > 0.0 && x.is_finite()) => {
            bail!("{} must be a positive number, got {x}", names.of(key))
        }
        _ => Ok(v),
    }
}

/// Resolves `req` against `model`, read from `text` (the generated code is chosen by the
/// model's structure and takes the numbers of `text`). `names` names the settings in errors.
pub fn resolve(model: &Model, text: &str, req: &Request, names: Names) -> Result<Resolved> {
    let sim = &model.simulation;
    let method = req.integrator.unwrap_or(sim.integrator);
    let rtol = positive(names, "rtol", req.rtol)?.unwrap_or(sim.rtol);
    let atol = positive(names, "atol", req.atol)?.unwrap_or(if req.rtol.is_some() {
        rtol * 1e-2
    } else {
        sim.atol
    });
    let dt = positive(names, "dt", req.dt)?.unwrap_or(sim.dt);
    let t_end = positive(names, "t_end", req.t_end)?.unwrap_or(sim.t_end);
    if !method.is_fixed_step() && rtol < flexmb_runtime::integrate::MIN_RTOL {
        bail!(
            "{}: {}",
            names.of("rtol"),
            flexmb_runtime::integrate::rtol_too_small(rtol)
        );
    }
    if req.t_end.is_some() {
        flexmb_runtime::integrate::check_output_points(
            t_end,
            sim.output_step.min(t_end),
            &names.of("t_end"),
            "the model's `output_step`",
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let torque_scale = positive(names, "torque_scale", req.torque_scale)?.unwrap_or(1.0);
    let mut settings = Settings::new(method, rtol, atol, dt);
    settings.relinearize = match req.relinearize {
        None => 0,
        Some(k) if k >= 1 => k as usize,
        Some(k) => bail!(
            "{} {k}: the steps between two refreshes of ETDRK4's linear part must be a whole \
             number of 1 or more (1: every step)",
            names.of("relinearize")
        ),
    };
    let kind = req.solution;
    let (grid, rows) = {
        let grid = output_grid(t_end, sim.output_step.min(t_end));
        if kind == SolutionKind::Zero {
            let rows = (0..grid.len()).collect();
            (grid, rows)
        } else {
            // A fixed-step method steps to every sample: sampled finer than a `dt` it was
            // given, it would take 2 ms steps whatever `dt` says (ETDRK4's point is the
            // longer step). Its default step keeps the 2 ms samples (and steps).
            let sample = if method.is_fixed_step() && req.dt.is_some() {
                SAMPLE_STEP.max(dt)
            } else {
                SAMPLE_STEP
            };
            refine(&grid, sample.max(t_end / 20_000.0))
        }
    };
    // The generated path: check up front that this model has generated code (without a
    // path, take it where it has, else the generic path, and say why).
    let (generated, path_note) = match req.path {
        Some(PathKind::Generic) => (None, format!("generic ({})", names.set("path", "generic"))),
        Some(PathKind::Generated) | None => {
            match crate::generated::code_for(model, text, kind, req.first_order) {
                Ok(f) => {
                    let served = if flexmb_runtime::generated::source_hash(text) == f.source_hash()
                    {
                        ""
                    } else {
                        ", a model of the same structure: the code takes this file's numbers as \
                         inputs"
                    };
                    let note = format!(
                        "generated (the code built from {}{served}{})",
                        // The file it was built from (a copy of its text matches too).
                        f.source(),
                        if req.path.is_none() {
                            format!("; {} for the reference", names.set("path", "generic"))
                        } else {
                            String::new()
                        }
                    );
                    (Some(text.to_string()), note)
                }
                Err(e) if req.path.is_some() => match names {
                    Names::Flags => bail!("{}: {e}", model.source.display()),
                    Names::Keys => bail!(
                        "{}: {}; or use {}",
                        model.source.display(),
                        crate::generated::reason_only(&e),
                        names.set("path", "generic")
                    ),
                },
                Err(e) => (
                    None,
                    format!("generic ({})", crate::generated::reason_only(&e)),
                ),
            }
        }
    };
    Ok(Resolved {
        kind,
        method,
        settings,
        t_end,
        grid,
        rows,
        control: req.control.unwrap_or(model.control.enabled),
        first_order: req.first_order,
        torque_scale,
        generated,
        path_note,
    })
}

impl Resolved {
    /// The solution's options with the control `on` or off.
    pub fn options(&self, on: bool) -> Options {
        Options {
            control: Some(on),
            torque_scale: self.torque_scale,
            first_order: self.first_order,
        }
    }

    /// Whether the generated code steps the run.
    pub fn on_generated(&self) -> bool {
        self.generated.is_some()
    }

    /// Integrates solution `kind` of `model` (this request's, or the nonlinear reference of a
    /// perturbed run) with the control `on` or off, reporting to `progress` as its run `index`.
    pub fn run_kind(
        &self,
        model: &Model,
        kind: SolutionKind,
        on: bool,
        progress: &Progress,
        index: usize,
    ) -> Result<Run, Stop> {
        run_one(
            model,
            kind,
            &self.options(on),
            &self.grid,
            &self.rows,
            &self.settings,
            progress,
            index,
            self.generated.as_deref(),
        )
    }

    /// Integrates the request with its control setting, quietly.
    pub fn run(&self, model: &Model) -> Result<Run, Stop> {
        let quiet = Progress::new(true, self.t_end, vec![String::new()]);
        self.run_kind(model, self.kind, self.control, &quiet, 0)
    }
}

/// The output grid with points added between its points so that no step exceeds `step`; returns
/// the refined grid and the indices of the original points in it (kept exactly).
pub fn refine(grid: &[f64], step: f64) -> (Vec<f64>, Vec<usize>) {
    let mut fine = Vec::with_capacity(grid.len());
    let mut rows = Vec::with_capacity(grid.len());
    for (i, &t) in grid.iter().enumerate() {
        if i > 0 {
            let a = grid[i - 1];
            let k = ((t - a) / step - 1e-9).ceil().max(1.0) as usize;
            fine.extend((1..k).map(|j| a + (t - a) * j as f64 / k as f64));
        }
        rows.push(fine.len());
        fine.push(t);
    }
    (fine, rows)
}

/// Builds and integrates one solution over `grid`, recording every body's snapshot.
#[allow(clippy::too_many_arguments)]
pub fn run_one(
    model: &Model,
    kind: SolutionKind,
    opts: &Options,
    grid: &[f64],
    rows: &[usize],
    settings: &Settings,
    progress: &Progress,
    index: usize,
    generated: Option<&str>,
) -> Result<Run, Stop> {
    let start = Instant::now();
    let sol = solution::Solution::try_new(model, kind, opts).map_err(|e| e.to_string())?;
    let solution::Solution {
        mut dynamics,
        observer,
        x0,
        planar,
        ..
    } = sol;
    // --path generated: the same solution, stepped by the scene's generated code, whose
    // projected systems hold a planar scene's out-of-plane coordinates in every solution (the
    // generic zero order integrates them; they stay exactly zero).
    let mut planar = planar;
    if let Some(text) = generated {
        dynamics = crate::generated::dynamics_for(model, text, kind, opts)?;
        planar |= model.is_planar();
    }
    let setup = start.elapsed();
    let mut samples: Vec<Sample> = Vec::with_capacity(grid.len());
    let mut x_end = x0.as_slice().to_vec();
    // The plant's dimension: what the state holds after it is the law's state (an observer's
    // estimate of the design form's first-order state, named after it).
    let form = opts.first_order.unwrap_or(model.simulation.first_order);
    let plant = match kind {
        SolutionKind::Nonlinear => Nonlinear::new(model).layout.dim(),
        SolutionKind::Perturbed => {
            flexmb_runtime::dynamics::Dynamics::dim(&FirstOrder::new(model, form))
        }
        SolutionKind::Zero => x0.len(),
    };
    let estimate_names: Vec<String> = if x0.len() > plant {
        let fo = FirstOrder::new(model, form);
        (0..x0.len() - plant)
            .map(|i| {
                let name = flexmb_runtime::dynamics::Dynamics::state_name(&fo, fo.n0() + i);
                format!("x_hat.{}", name.trim_end_matches(" (first order)"))
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut estimate: Vec<Vec<f64>> = Vec::new();
    // The generated perturbed path writes its output rows without allocating
    // (`first_order::Totals`); the generic path keeps the generic totals, its reference.
    let mut fast = (generated.is_some() && kind == SolutionKind::Perturbed).then(|| {
        let form = opts.first_order.unwrap_or(model.simulation.first_order);
        Totals::new(&FirstOrder::new(model, form))
    });
    let width = fast.as_ref().map_or(0, Totals::width);
    let mut out_rows: Vec<f64> = Vec::with_capacity(grid.len() * width);
    let stats = {
        let mut obs = |t: f64, x: &[f64]| -> Result<(), String> {
            match fast.as_mut() {
                Some(totals) => {
                    let n = out_rows.len();
                    out_rows.resize(n + width, 0.0);
                    totals.write(x, &mut out_rows[n..]);
                }
                None => samples.push(Sample {
                    t,
                    bodies: observer.snapshot(x),
                }),
            }
            if x.len() > plant {
                estimate.push(x[plant..].to_vec());
            }
            x_end.clear();
            x_end.extend_from_slice(x);
            progress.report(index, t);
            Ok(())
        };
        integrate(dynamics.as_mut(), x0.as_slice(), grid, settings, &mut obs)
    }
    .map_err(|e| Stop {
        t: e.time(),
        message: e.to_string(),
    })?;
    if width > 0 {
        // The rows back into snapshots for the pictures and the summary (after the run).
        let n_q: Vec<usize> = model.bodies.iter().map(|b| b.n_q()).collect();
        samples.extend(
            grid.iter()
                .zip(out_rows.chunks_exact(width))
                .map(|(&t, row)| Sample {
                    t,
                    bodies: snapshots_of_row(row, &n_q),
                }),
        );
    }
    let control = opts.control.unwrap_or(model.control.enabled);
    Ok(Run {
        control,
        controlled: control && model.control.law != ControlLaw::None && !model.actuators.is_empty(),
        samples,
        rows: rows.to_vec(),
        x_end,
        stats,
        wall: start.elapsed(),
        setup,
        planar,
        estimate,
        estimate_names,
    })
}

/// A solution stepped by RK4 from outside, with inputs set between steps: what
/// [`rk4_stepper`] builds for the Python package's stepper and the FMU.
pub struct Stepping {
    /// The request as resolved (its path and why).
    pub resolved: Resolved,
    /// The solution from its initial state, steps of at most `dt`.
    pub stepper: flexmb_runtime::integrate::FixedStepper,
    /// What turns the stepper's state into each body's snapshot (the `states.csv` columns).
    pub observer: Box<dyn flexmb_runtime::output::Snapshots>,
    /// The torques and forces the solution adds to the model file's
    /// ([`Model::with_inputs`]).
    pub inputs: std::sync::Arc<flexmb_runtime::model::inputs::Inputs>,
}

/// The request `req` of `model` (read from `text`) stepped by RK4 at steps of at most `dt`
/// (its integrator settings are those), on its path, with inputs. `names` names the settings
/// in errors.
pub fn rk4_stepper(
    model: &Model,
    text: &str,
    req: &Request,
    dt: f64,
    names: Names,
) -> Result<Stepping> {
    let (model, inputs) = model.with_inputs();
    let req = Request {
        integrator: Some(IntegratorKind::Rk4),
        dt: Some(dt),
        ..req.clone()
    };
    let resolved = resolve(&model, text, &req, names)?;
    let opts = resolved.options(resolved.control);
    let kind = resolved.kind;
    let mut sol = solution::Solution::try_new(&model, kind, &opts)
        .map_err(|e| anyhow::anyhow!("{}: {e}", model.source.display()))?;
    if let Some(text) = &resolved.generated {
        sol.dynamics = crate::generated::dynamics_for(&model, text, kind, &opts)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let stepper =
        flexmb_runtime::integrate::FixedStepper::new(sol.dynamics, sol.x0.as_slice(), 0.0, dt);
    Ok(Stepping {
        resolved,
        stepper,
        observer: sol.observer,
        inputs,
    })
}

/// The number of elastic coordinates of each body in the snapshots of solution `kind` (none at
/// zero order): what names the `q` and `p` columns of `states.csv`.
pub fn elastic_counts(model: &Model, kind: SolutionKind) -> Vec<usize> {
    (model.bodies.iter())
        .map(|b| {
            if kind == SolutionKind::Zero {
                0
            } else {
                b.n_q()
            }
        })
        .collect()
}
