//! `flexmb sweep MODEL --spec SWEEP.toml --out DIR`: many runs of one model with some of its
//! numbers drawn or gridded (`[[vary]]`), on all cores, each on the generated path where the
//! build has the model's structure (the generated code takes the numbers as inputs: no
//! rebuild). Run `i` draws its numbers from stream `i` of a PCG generator seeded with the
//! sweep's seed, so the draws do not depend on the number of threads. Writes `DIR/summary.csv`,
//! one row per run.

use crate::progress::Progress;
use crate::simulate::run_one;
use anyhow::{anyhow, bail, Context, Result};
use flexmb_runtime::control::lqr::elastic_energy;
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::integrate::{output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{edit, BodyKind, FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, SolutionKind};
use rand::Rng;
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Model file (TOML).
    pub model: PathBuf,
    /// The sweep (TOML): `runs`, `seed`, `solution`, `control`, the run settings and one
    /// `[[vary]]` per number (docs/cli.md, "sweep").
    #[arg(long)]
    pub spec: PathBuf,
    /// Output directory (summary.csv; with --states, run_NNNN/states.csv).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write each run's states.csv.
    #[arg(long)]
    pub states: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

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

/// One run's row of summary.csv.
struct Outcome {
    /// `ok`, `stopped` or `invalid` (a draw the model file refuses).
    status: &'static str,
    path: &'static str,
    t_stop: f64,
    /// Why it stopped, or why the model refused it.
    message: String,
    /// Per body: the final 1-2-3 angles (rad), the largest |q| (m) and the largest deflection
    /// at an end of the beam (m; NaN for a rigid body).
    bodies: Vec<([f64; 3], f64, f64)>,
    elastic_energy: f64,
    wall: f64,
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

pub fn run(args: &SweepArgs) -> Result<()> {
    let model = Model::from_file(&args.model)?;
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("cannot read {}", args.model.display()))?;
    let spec_text = std::fs::read_to_string(&args.spec)
        .with_context(|| format!("cannot read {}", args.spec.display()))?;
    let spec: Spec = toml::from_str(&spec_text).map_err(|e| {
        anyhow!(
            "{}: {e}\n  fix: the keys are runs, seed, solution, control, integrator, rtol, atol, \
             dt, t_end, first_order and [[vary]] tables of path and one of normal, uniform, values",
            args.spec.display()
        )
    })?;
    let base: toml::Value = toml::from_str(&text).map_err(|e| anyhow!("{e}"))?;
    let laws = laws(&spec, &args.spec, &base)?;
    check_reach(&laws, &text, &args.spec, &args.model)?;
    let grid_runs: Option<usize> = (laws.iter())
        .filter_map(|(_, l)| match l {
            Law::Grid(v) => Some(v.len()),
            _ => None,
        })
        .reduce(|a, b| a * b);
    let n = match (grid_runs, spec.runs) {
        (Some(g), Some(r)) if g != r => bail!(
            "{}: runs = {r}, but the grids of `values` make {g} runs\n  fix: leave `runs` out \
             (a grid's runs are the product of its values)",
            args.spec.display()
        ),
        (Some(g), _) => g,
        (None, Some(r)) if r > 0 => r,
        _ => bail!(
            "{}: no runs\n  fix: give `runs = N` (N > 0), or a `[[vary]]` with `values`",
            args.spec.display()
        ),
    };
    let kind = match spec.solution.as_deref().unwrap_or("nonlinear") {
        "zero" => SolutionKind::Zero,
        "perturbed" => SolutionKind::Perturbed,
        "nonlinear" => SolutionKind::Nonlinear,
        s => bail!(
            "{}: solution = \"{s}\"\n  fix: \"zero\", \"perturbed\" or \"nonlinear\"",
            args.spec.display()
        ),
    };
    let form = match spec.first_order.as_deref() {
        None => None,
        Some("paper") => Some(FirstOrderForm::Paper),
        Some("free_joint") | Some("free-joint") => Some(FirstOrderForm::FreeJoint),
        Some(s) => bail!(
            "{}: first_order = \"{s}\"\n  fix: \"paper\" or \"free_joint\"",
            args.spec.display()
        ),
    };
    let sim = &model.simulation;
    let method = match spec.integrator.as_deref() {
        None => sim.integrator,
        Some(name) => IntegratorKind::from_name(name).ok_or_else(|| {
            anyhow!(
                "{}: integrator = \"{name}\"\n  fix: rk4, dp45, dop853, trbdf2, esdirk4 or etdrk4",
                args.spec.display()
            )
        })?,
    };
    let positive = |name: &str, v: Option<f64>| -> Result<Option<f64>> {
        match v {
            Some(x) if !(x > 0.0 && x.is_finite()) => {
                bail!(
                    "{}: {name} = {x}\n  fix: a positive number",
                    args.spec.display()
                )
            }
            v => Ok(v),
        }
    };
    let rtol = positive("rtol", spec.rtol)?.unwrap_or(sim.rtol);
    let atol = positive("atol", spec.atol)?.unwrap_or(sim.atol);
    let dt = positive("dt", spec.dt)?.unwrap_or(sim.dt);
    let t_end = positive("t_end", spec.t_end)?.unwrap_or(sim.t_end);
    let settings = Settings::new(method, rtol, atol, dt);
    let grid = output_grid(t_end, sim.output_step.min(t_end));
    let rows: Vec<usize> = (0..grid.len()).collect();
    let opts = Options {
        control: spec.control,
        first_order: form,
        ..Options::default()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let done = AtomicUsize::new(0);
    let started = Instant::now();
    let paths: Vec<&str> = laws.iter().map(|(p, _)| p.as_str()).collect();
    let one = |i: usize| -> (Vec<f64>, Outcome) {
        let values = numbers(&laws, spec.seed, i);
        let start = Instant::now();
        let edits: Vec<(&str, f64)> = paths.iter().copied().zip(values.iter().copied()).collect();
        let outcome = (|| -> Outcome {
            let invalid = |message: String| Outcome {
                status: "invalid",
                path: "",
                t_stop: 0.0,
                message,
                bodies: Vec::new(),
                elastic_energy: f64::NAN,
                wall: 0.0,
            };
            let run_text = match edit::with_numbers(&text, &edits) {
                Ok(t) => t,
                Err(e) => return invalid(e),
            };
            let mut m = match Model::from_str(&run_text, &args.model) {
                Ok(m) => m,
                Err(e) => return invalid(e.to_string()),
            };
            m.simulation.t_end = t_end;
            let generated = flexmb::generated::code_for(&m, &run_text, kind, form).ok();
            let quiet = Progress::new(true, t_end, vec![String::new()]);
            let gen_text = generated.map(|_| run_text.as_str());
            let path = if generated.is_some() {
                "generated"
            } else {
                "generic"
            };
            match run_one(
                &m, kind, &opts, &grid, &rows, &settings, &quiet, 0, gen_text,
            ) {
                Ok(r) => {
                    let last = &r.samples[r.samples.len() - 1].bodies;
                    let bodies = (m.bodies.iter().enumerate())
                        .map(|(b, body)| {
                            let th = last[b].theta;
                            let qmax = (r.samples.iter())
                                .flat_map(|s| s.bodies[b].q.iter())
                                .fold(f64::NAN, |a: f64, q| a.max(q.abs()));
                            // `Phi` at both ends of a beam: the deflection there is `Phi q`.
                            let ends: Vec<nalgebra::DMatrix<f64>> = match &body.kind {
                                BodyKind::Beam(bm) => {
                                    let ig = Integrals::of_body(body);
                                    bm.xi.iter().map(|&xi| ig.phi_at(xi)).collect()
                                }
                                BodyKind::Rigid(_) => Vec::new(),
                            };
                            let tip = (r.samples.iter())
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
                    if args.states {
                        let dir = args.out.join(format!("run_{i:04}"));
                        let _ = std::fs::create_dir_all(&dir);
                        let _ = crate::csv::write_states_csv(&dir.join("states.csv"), &m, &r);
                    }
                    Outcome {
                        status: "ok",
                        path,
                        t_stop: t_end,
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
        })();
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        if !args.quiet {
            let width = 30;
            let bar = "#".repeat(k * width / n) + &".".repeat(width - k * width / n);
            eprint!("\r  sweep [{bar}] {k}/{n} runs");
        }
        (
            values,
            Outcome {
                wall: start.elapsed().as_secs_f64(),
                ..outcome
            },
        )
    };
    let results: Vec<(Vec<f64>, Outcome)> = (0..n).into_par_iter().map(one).collect();
    if !args.quiet {
        eprintln!();
    }
    // summary.csv
    let mut csv = String::new();
    let mut head = vec!["run".to_string()];
    head.extend(paths.iter().map(|p| p.to_string()));
    head.extend(["status", "path", "t_stop", "elastic_energy"].map(String::from));
    for b in &model.bodies {
        for a in ["1", "2", "3"] {
            head.push(format!("{}.theta.{a}", b.name));
        }
        head.push(format!("{}.max_abs_q", b.name));
        head.push(format!("{}.max_tip_deflection", b.name));
    }
    head.push("wall_s".to_string());
    writeln!(csv, "{}", head.join(","))?;
    for (i, (values, o)) in results.iter().enumerate() {
        let mut row = vec![i.to_string()];
        row.extend(values.iter().map(|v| format!("{v:e}")));
        // `ok`, or why the run stopped: one quoted field, without line breaks.
        let status = match o.status {
            "ok" => "ok".to_string(),
            s => format!(
                "\"{s}: {}\"",
                o.message.replace('"', "'").replace('\n', " ")
            ),
        };
        row.extend([
            status,
            o.path.to_string(),
            format!("{:e}", o.t_stop),
            format!("{:e}", o.elastic_energy),
        ]);
        for b in 0..model.bodies.len() {
            match o.bodies.get(b) {
                Some((th, q, tip)) => {
                    row.extend(th.iter().map(|v| format!("{v:e}")));
                    row.push(format!("{q:e}"));
                    row.push(format!("{tip:e}"));
                }
                None => row.extend(["NaN"; 5].map(String::from)),
            }
        }
        row.push(format!("{:.6}", o.wall));
        writeln!(csv, "{}", row.join(","))?;
    }
    let file = args.out.join("summary.csv");
    std::fs::write(&file, csv).with_context(|| format!("cannot write {}", file.display()))?;
    let count = |s: &str| results.iter().filter(|(_, o)| o.status == s).count();
    let on_generated = results
        .iter()
        .filter(|(_, o)| o.path == "generated")
        .count();
    println!(
        "sweep of {} ({}): {n} runs, {} ok, {} stopped, {} invalid; {on_generated} on the \
         generated path, {} on the generic one; {:.2} s wall on {} threads",
        args.model.display(),
        match kind {
            SolutionKind::Zero => "zero order",
            SolutionKind::Perturbed => "perturbed",
            SolutionKind::Nonlinear => "nonlinear",
        },
        count("ok"),
        count("stopped"),
        count("invalid"),
        results.iter().filter(|(_, o)| o.path == "generic").count(),
        started.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    println!("wrote {}", file.display());
    Ok(())
}
