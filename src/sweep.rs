//! `flexmb sweep MODEL --spec SWEEP.toml --out DIR`: many runs of one model with some of its
//! numbers drawn or gridded (`[[vary]]`), on all cores, each on the generated path where the
//! build has the model's structure (the generated code takes the numbers as inputs: no
//! rebuild). Run `i` draws its numbers from stream `i` of a PCG generator seeded with the
//! sweep's seed, so the draws do not depend on the number of threads. Writes `DIR/summary.csv`,
//! one row per run.

use crate::cli::SweepArgs;
use crate::request::{resolve, Names, Request};
use anyhow::{anyhow, bail, Context, Result};
use flexmb_runtime::control::lqr::elastic_energy;
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::integrate::IntegratorKind;
use flexmb_runtime::model::{edit, BodyKind, FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::SolutionKind;
use rand::Rng;
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The sweep file.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Spec {
    runs: Option<usize>,
    #[serde(default)]
    seed: u64,
    solution: Option<String>,
    control: Option<bool>,
    integrator: Option<String>,
    rtol: Option<f64>,
    atol: Option<f64>,
    dt: Option<f64>,
    t_end: Option<f64>,
    first_order: Option<String>,
    #[serde(default)]
    vary: Vec<Vary>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Vary {
    path: String,
    normal: Option<Normal>,
    uniform: Option<Uniform>,
    values: Option<Vec<f64>>,
}

#[derive(Deserialize, Debug, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct Normal {
    mean: f64,
    std: f64,
}

#[derive(Deserialize, Debug, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct Uniform {
    low: f64,
    high: f64,
}

/// How one number varies.
#[derive(Debug, Clone)]
enum Law {
    Normal(rand_distr::Normal<f64>),
    Uniform(f64, f64),
    Grid(Vec<f64>),
}

/// The spec's numbers, checked: each `[[vary]]`'s path and law.
fn laws(spec: &Spec, file: &Path, base: &toml::Value) -> Result<Vec<(String, Law)>> {
    let mut out = Vec::new();
    for (k, v) in spec.vary.iter().enumerate() {
        let at = format!("{}: [[vary]] {} (`{}`)", file.display(), k + 1, v.path);
        edit::get(base, &v.path).map_err(|e| {
            anyhow!("{at}: {e}\n  fix: give the path of a number of the model file")
        })?;
        let law = match (v.normal, v.uniform, &v.values) {
            (Some(n), None, None) => {
                if !(n.std >= 0.0 && n.std.is_finite() && n.mean.is_finite()) {
                    bail!("{at}: normal = {{ mean = {}, std = {} }}\n  fix: a finite mean and a std >= 0", n.mean, n.std);
                }
                Law::Normal(
                    rand_distr::Normal::new(n.mean, n.std).map_err(|e| anyhow!("{at}: {e}"))?,
                )
            }
            (None, Some(u), None) => {
                if !(u.low < u.high && u.low.is_finite() && u.high.is_finite()) {
                    bail!("{at}: uniform = {{ low = {}, high = {} }}\n  fix: finite bounds with low < high", u.low, u.high);
                }
                Law::Uniform(u.low, u.high)
            }
            (None, None, Some(values)) => {
                if values.is_empty() || values.iter().any(|x| !x.is_finite()) {
                    bail!("{at}: values = {values:?}\n  fix: one finite value or more");
                }
                Law::Grid(values.clone())
            }
            _ => bail!(
                "{at}: give exactly one of `normal = {{ mean, std }}`, `uniform = {{ low, high }}` \
                 and `values = [..]`"
            ),
        };
        out.push((v.path.clone(), law));
    }
    Ok(out)
}

/// The numbers of run `i` of `n`: each grid's entry (the last `[[vary]]` with values varies
/// fastest) and each draw, from the seed's stream `i`.
fn numbers(laws: &[(String, Law)], seed: u64, i: usize) -> Vec<f64> {
    let mut rng = Pcg64::new(u128::from(seed), i as u128);
    let mut rest = i;
    let mut grid_index: Vec<usize> = vec![0; laws.len()];
    for (k, (_, law)) in laws.iter().enumerate().rev() {
        if let Law::Grid(v) = law {
            grid_index[k] = rest % v.len();
            rest /= v.len();
        }
    }
    (laws.iter().enumerate())
        .map(|(k, (_, law))| match law {
            Law::Normal(d) => rng.sample(d),
            Law::Uniform(lo, hi) => rng.random_range(*lo..*hi),
            Law::Grid(v) => v[grid_index[k]],
        })
        .collect()
}

/// How one run went: the metrics of its row of summary.csv.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// `ok`, `stopped` or `invalid` (a draw the model file refuses).
    pub status: &'static str,
    /// `generated` or `generic` (empty if it did not run).
    pub path: &'static str,
    pub t_stop: f64,
    /// Why it stopped, or why the model refused it.
    pub message: String,
    /// Per body: the final 1-2-3 angles (rad), the largest |q| (m) and the largest deflection
    /// at an end of the beam (m; NaN for a rigid body), over the output grid.
    pub bodies: Vec<([f64; 3], f64, f64)>,
    pub elastic_energy: f64,
    pub wall: f64,
}

/// Refuses a law that can draw a number the model file refuses (a negative length, say): the
/// grid's values, a uniform law's bounds, a normal law's mean +- 6 standard deviations (one draw
/// in 5e8 falls beyond) are each set in the file and validated.
fn check_reach(laws: &[(String, Law)], text: &str, file: &Path, model: &Path) -> Result<()> {
    for (k, (path, law)) in laws.iter().enumerate() {
        let (what, values): (&str, Vec<f64>) = match law {
            Law::Grid(v) => ("the value", v.clone()),
            Law::Uniform(lo, hi) => ("the bound", vec![*lo, *hi]),
            Law::Normal(d) => (
                "6 standard deviations from the mean,",
                vec![d.mean() - 6.0 * d.std_dev(), d.mean() + 6.0 * d.std_dev()],
            ),
        };
        for v in values {
            let refused = edit::with_numbers(text, &[(path.as_str(), v)]).and_then(|t| {
                Model::from_str(&t, model)
                    .map(drop)
                    .map_err(|e| e.to_string())
            });
            if let Err(e) = refused {
                bail!(
                    "{}: [[vary]] {} (`{path}`) can draw {v:e} ({what} {v:e}), which the model \
                     refuses:\n  {e}\n  fix: a law within the valid range (a uniform one, or a \
                     normal one whose mean is more than 6 standard deviations inside it)",
                    file.display(),
                    k + 1
                );
            }
        }
    }
    Ok(())
}

/// A sweep ready to run: the model, its text, the laws of the varied numbers, the number of
/// runs and the request every run makes. Run `i` ([`Sweep::run`]) depends on `i` and the seed
/// alone, so runs can go in any order, on any number of threads or machines.
pub struct Sweep {
    model_path: PathBuf,
    text: String,
    model: Model,
    laws: Vec<(String, Law)>,
    seed: u64,
    runs: usize,
    request: Request,
    t_end: f64,
}

/// One run's row of `summary.csv`.
#[derive(Clone, Debug)]
pub struct Row {
    /// The varied numbers, in the spec's order.
    pub values: Vec<f64>,
    pub outcome: Outcome,
}

impl Sweep {
    /// The sweep of spec file `spec_path` over the model file `model_path`.
    pub fn load(model_path: &Path, spec_path: &Path) -> Result<Sweep> {
        let text = std::fs::read_to_string(model_path)
            .with_context(|| format!("cannot read {}", model_path.display()))?;
        let spec_text = std::fs::read_to_string(spec_path)
            .with_context(|| format!("cannot read {}", spec_path.display()))?;
        Sweep::from_texts(&text, model_path, &spec_text, spec_path)
    }

    /// The sweep of spec `spec_text` (read from `spec_path`, which messages name) over the
    /// model `text` (read from `model_path`).
    pub fn from_texts(
        text: &str,
        model_path: &Path,
        spec_text: &str,
        spec_path: &Path,
    ) -> Result<Sweep> {
        let model = Model::from_str(text, model_path)?;
        let spec: Spec = toml::from_str(spec_text).map_err(|e| {
            anyhow!(
                "{}: {e}\n  fix: the keys are runs, seed, solution, control, integrator, rtol, \
                 atol, dt, t_end, first_order and [[vary]] tables of path and one of normal, \
                 uniform, values",
                spec_path.display()
            )
        })?;
        let base: toml::Value = toml::from_str(text).map_err(|e| anyhow!("{e}"))?;
        let laws = laws(&spec, spec_path, &base)?;
        check_reach(&laws, text, spec_path, model_path)?;
        let grid_runs: Option<usize> = (laws.iter())
            .filter_map(|(_, l)| match l {
                Law::Grid(v) => Some(v.len()),
                _ => None,
            })
            .reduce(|a, b| a * b);
        let runs = match (grid_runs, spec.runs) {
            (Some(g), Some(r)) if g != r => bail!(
                "{}: runs = {r}, but the grids of `values` make {g} runs\n  fix: leave `runs` \
                 out (a grid's runs are the product of its values)",
                spec_path.display()
            ),
            (Some(g), _) => g,
            (None, Some(r)) if r > 0 => r,
            _ => bail!(
                "{}: no runs\n  fix: give `runs = N` (N > 0), or a `[[vary]]` with `values`",
                spec_path.display()
            ),
        };
        let s = spec.solution.as_deref().unwrap_or("nonlinear");
        let solution = SolutionKind::from_name(s).ok_or_else(|| {
            anyhow!(
                "{}: solution = \"{s}\"\n  fix: \"zero\", \"perturbed\" or \"nonlinear\"",
                spec_path.display()
            )
        })?;
        let first_order = match spec.first_order.as_deref() {
            None => None,
            Some(s) => Some(FirstOrderForm::from_name(s).ok_or_else(|| {
                anyhow!(
                    "{}: first_order = \"{s}\"\n  fix: \"paper\" or \"free_joint\"",
                    spec_path.display()
                )
            })?),
        };
        let integrator = match spec.integrator.as_deref() {
            None => None,
            Some(name) => Some(IntegratorKind::from_name(name).ok_or_else(|| {
                anyhow!(
                    "{}: integrator = \"{name}\"\n  fix: rk4, dp45, dop853, trbdf2, esdirk4 or \
                     etdrk4",
                    spec_path.display()
                )
            })?),
        };
        let request = Request {
            control: spec.control,
            integrator,
            rtol: spec.rtol,
            atol: spec.atol,
            dt: spec.dt,
            t_end: spec.t_end,
            first_order,
            ..Request::new(solution)
        };
        // The settings once, on the model as the file has it: a bad one is the spec's.
        let resolved = resolve(&model, text, &request, Names::Keys).map_err(|e| {
            anyhow!(
                "{}: {e}\n  fix: the spec's run settings",
                spec_path.display()
            )
        })?;
        Ok(Sweep {
            model_path: model_path.to_path_buf(),
            text: text.to_string(),
            t_end: resolved.t_end,
            model,
            laws,
            seed: spec.seed,
            runs,
            request,
        })
    }

    /// The number of runs.
    pub fn runs(&self) -> usize {
        self.runs
    }

    /// The model as its file has it.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The varied paths, in the spec's order.
    pub fn paths(&self) -> Vec<&str> {
        self.laws.iter().map(|(p, _)| p.as_str()).collect()
    }

    /// The solution every run computes.
    pub fn solution(&self) -> SolutionKind {
        self.request.solution
    }

    /// The numbers of run `i`.
    pub fn draws(&self, i: usize) -> Vec<f64> {
        numbers(&self.laws, self.seed, i)
    }

    /// The model file of run `i`: the model's text with run `i`'s numbers set.
    pub fn run_text(&self, i: usize) -> Result<String, String> {
        let values = self.draws(i);
        let edits: Vec<(&str, f64)> = self.paths().into_iter().zip(values).collect();
        edit::with_numbers(&self.text, &edits)
    }

    /// Run `i`: its numbers, then the run of the model with them (the request `flexmb
    /// simulate` makes with the spec's settings), its metrics, or why it did not run. With
    /// `states`, its states.csv is written there.
    pub fn run(&self, i: usize, states: Option<&Path>) -> Row {
        let start = Instant::now();
        let values = self.draws(i);
        let outcome = self.outcome(i, states);
        Row {
            values,
            outcome: Outcome {
                wall: start.elapsed().as_secs_f64(),
                ..outcome
            },
        }
    }

    fn outcome(&self, i: usize, states: Option<&Path>) -> Outcome {
        let invalid = |message: String| Outcome {
            status: "invalid",
            path: "",
            t_stop: 0.0,
            message,
            bodies: Vec::new(),
            elastic_energy: f64::NAN,
            wall: 0.0,
        };
        let run_text = match self.run_text(i) {
            Ok(t) => t,
            Err(e) => return invalid(e),
        };
        let m = match Model::from_str(&run_text, &self.model_path) {
            Ok(m) => m,
            Err(e) => return invalid(e.to_string()),
        };
        let resolved = match resolve(&m, &run_text, &self.request, Names::Keys) {
            Ok(r) => r,
            Err(e) => return invalid(e.to_string()),
        };
        let path = if resolved.on_generated() {
            "generated"
        } else {
            "generic"
        };
        let kind = self.request.solution;
        match resolved.run(&m) {
            Ok(r) => {
                let grid_rows = || r.rows.iter().map(|&k| &r.samples[k]);
                let last = &r.samples[r.samples.len() - 1].bodies;
                let bodies = (m.bodies.iter().enumerate())
                    .map(|(b, body)| {
                        let th = last[b].theta;
                        let qmax = grid_rows()
                            .flat_map(|s| s.bodies[b].q.iter())
                            .fold(f64::NAN, |a: f64, q| a.max(q.abs()));
                        // `Phi` at both ends of a beam: the deflection there is `Phi q`.
                        let ends: Vec<nalgebra::DMatrix<f64>> = match &body.kind {
                            BodyKind::Beam(bm) => {
                                let ig = Integrals::of_body(body);
                                bm.xi.iter().map(|&xi| ig.phi_at(xi)).collect()
                            }
                            BodyKind::Modal(m) => {
                                vec![Integrals::of_body(body).nodes[m.tip].1.clone()]
                            }
                            BodyKind::Rigid(_) => Vec::new(),
                        };
                        let tip = grid_rows()
                            .filter(|s| s.bodies[b].q.len() == body.n_q() && body.n_q() > 0)
                            .flat_map(|s| {
                                let q = nalgebra::DVector::from_column_slice(&s.bodies[b].q);
                                ends.iter().map(move |phi| (phi * &q).norm())
                            })
                            .fold(f64::NAN, f64::max);
                        ([th.x, th.y, th.z], qmax, tip)
                    })
                    .collect();
                let energy = if kind == SolutionKind::Zero {
                    0.0
                } else {
                    elastic_energy(&Nonlinear::new(&m), last)
                };
                if let Some(dir) = states {
                    let dir = dir.join(format!("run_{i:04}"));
                    let _ = std::fs::create_dir_all(&dir);
                    let _ = crate::csv::write_states_csv(&dir.join("states.csv"), &m, &r);
                }
                Outcome {
                    status: "ok",
                    path,
                    t_stop: self.t_end,
                    message: String::new(),
                    bodies,
                    elastic_energy: energy,
                    wall: 0.0,
                }
            }
            Err(e) => Outcome {
                status: "stopped",
                path,
                t_stop: e.t.unwrap_or(0.0),
                message: e.message,
                bodies: Vec::new(),
                elastic_energy: f64::NAN,
                wall: 0.0,
            },
        }
    }

    /// The columns of `summary.csv`.
    pub fn header(&self) -> Vec<String> {
        let mut head = vec!["run".to_string()];
        head.extend(self.paths().iter().map(|p| p.to_string()));
        head.extend(["status", "path", "t_stop", "elastic_energy"].map(String::from));
        for b in &self.model.bodies {
            for a in ["1", "2", "3"] {
                head.push(format!("{}.theta.{a}", b.name));
            }
            head.push(format!("{}.max_abs_q", b.name));
            head.push(format!("{}.max_tip_deflection", b.name));
        }
        head.push("wall_s".to_string());
        head
    }

    /// `summary.csv` of `rows` (row `i` is run `i`).
    pub fn table(&self, rows: &[Row]) -> String {
        let mut csv = self.header().join(",");
        csv.push('\n');
        for (i, row) in rows.iter().enumerate() {
            let _ = writeln!(csv, "{}", row.fields(i, self.model.bodies.len()).join(","));
        }
        csv
    }
}

impl Outcome {
    /// `ok`, or why the run stopped or did not run (`stopped: ...`, `invalid: ...`).
    pub fn status(&self) -> String {
        match self.status {
            "ok" => "ok".to_string(),
            s => format!("{s}: {}", self.message),
        }
    }
}

impl Row {
    /// The numbers of the row after `run`, `paths`, `status` and `path`: `t_stop`,
    /// `elastic_energy`, each body's three angles, largest |q| and largest tip deflection, and
    /// `wall_s` (NaN where the run did not finish).
    pub fn metrics(&self, bodies: usize) -> Vec<f64> {
        let o = &self.outcome;
        let mut v = vec![o.t_stop, o.elastic_energy];
        for b in 0..bodies {
            match o.bodies.get(b) {
                Some((th, q, tip)) => v.extend([th[0], th[1], th[2], *q, *tip]),
                None => v.extend([f64::NAN; 5]),
            }
        }
        v.push(o.wall);
        v
    }

    /// The row of run `i` in `summary.csv`.
    fn fields(&self, i: usize, bodies: usize) -> Vec<String> {
        let mut row = vec![i.to_string()];
        row.extend(self.values.iter().map(|v| format!("{v:e}")));
        // `ok`, or why the run stopped: one quoted field, without line breaks.
        let o = &self.outcome;
        row.push(match o.status {
            "ok" => "ok".to_string(),
            _ => format!("\"{}\"", o.status().replace('"', "'").replace('\n', " ")),
        });
        row.push(o.path.to_string());
        let m = self.metrics(bodies);
        let (wall, numbers) = m.split_last().expect("wall_s is the last metric");
        row.extend(numbers.iter().map(|v| format!("{v:e}")));
        row.push(format!("{wall:.6}"));
        row
    }
}

pub fn run(args: &SweepArgs) -> Result<()> {
    let sweep = Sweep::load(&args.model, &args.spec)?;
    let n = sweep.runs();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let done = AtomicUsize::new(0);
    let started = Instant::now();
    let states = args.states.then_some(args.out.as_path());
    let one = |i: usize| -> Row {
        let row = sweep.run(i, states);
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        if !args.quiet {
            let width = 30;
            let bar = "#".repeat(k * width / n) + &".".repeat(width - k * width / n);
            eprint!("\r  sweep [{bar}] {k}/{n} runs");
        }
        row
    };
    let results: Vec<Row> = (0..n).into_par_iter().map(one).collect();
    if !args.quiet {
        eprintln!();
    }
    let file = args.out.join("summary.csv");
    std::fs::write(&file, sweep.table(&results))
        .with_context(|| format!("cannot write {}", file.display()))?;
    let count = |s: &str| results.iter().filter(|r| r.outcome.status == s).count();
    let on = |p: &str| results.iter().filter(|r| r.outcome.path == p).count();
    println!(
        "sweep of {} ({}): {n} runs, {} ok, {} stopped, {} invalid; {} on the generated path, \
         {} on the generic one; {:.2} s wall on {} threads",
        args.model.display(),
        match sweep.solution() {
            SolutionKind::Zero => "zero order",
            SolutionKind::Perturbed => "perturbed",
            SolutionKind::Nonlinear => "nonlinear",
        },
        count("ok"),
        count("stopped"),
        count("invalid"),
        on("generated"),
        on("generic"),
        started.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    println!("wrote {}", file.display());
    Ok(())
}
