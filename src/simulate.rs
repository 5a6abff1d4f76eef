//! `flexmb simulate` and `flexmb check`: load a model, run it, write `states.csv`, draw.

use crate::{IntegratorArg, SimulateArgs, Solution};
use anyhow::{bail, Context, Result};
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{BodyKind, Model};
use flexmb_runtime::zero_order::{BodyState, ZeroOrder};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

/// One output row: time and the state of every body.
pub struct Sample {
    pub t: f64,
    pub bodies: Vec<BodyState>,
}

fn positive(name: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x > 0.0 && x.is_finite()) => {
            bail!("--{name} must be a positive number, got {x}")
        }
        _ => Ok(v),
    }
}

pub fn run(args: &SimulateArgs) -> Result<()> {
    let model = Model::from_file(&args.model)?;
    let sim = &model.simulation;
    let method = match args.integrator {
        Some(IntegratorArg::Rk4) => IntegratorKind::Rk4,
        Some(IntegratorArg::Dp45) => IntegratorKind::Dp45,
        None => sim.integrator,
    };
    let rtol = positive("rtol", args.rtol)?.unwrap_or(sim.rtol);
    let atol = positive("atol", args.atol)?.unwrap_or(if args.rtol.is_some() {
        rtol * 1e-2
    } else {
        sim.atol
    });
    let dt = positive("dt", args.dt)?.unwrap_or(sim.dt);
    let t_end = positive("t-end", args.t_end)?.unwrap_or(sim.t_end);
    match args.solution {
        Solution::Zero => {}
        other => bail!(
            "--solution {} is not available yet (the first-order and full nonlinear models \
             come with issue 3); use --solution zero",
            format!("{other:?}").to_lowercase()
        ),
    }
    let settings = Settings::new(method, rtol, atol, dt);
    let grid = output_grid(t_end, sim.output_step.min(t_end));

    let mut sys = ZeroOrder::new(&model);
    let x0 = ZeroOrder::initial_state(&model);
    let mut samples: Vec<Sample> = Vec::with_capacity(grid.len());
    let start = Instant::now();
    let mut last_report = start;
    let quiet = args.quiet;
    let stats = {
        let probe = sys.clone();
        let mut observer = |t: f64, x: &[f64]| -> Result<(), String> {
            samples.push(Sample {
                t,
                bodies: probe.body_states(x),
            });
            if !quiet && last_report.elapsed().as_secs_f64() > 1.0 {
                last_report = Instant::now();
                eprint!(
                    "\r  t = {t:.3} s of {t_end} s ({:.0}%)   ",
                    100.0 * t / t_end
                );
                let _ = std::io::stderr().flush();
            }
            Ok(())
        };
        integrate(&mut sys, x0.as_slice(), &grid, &settings, &mut observer)
    };
    let wall = start.elapsed();
    if !quiet && wall.as_secs_f64() > 1.0 {
        eprintln!();
    }
    let stats = stats.with_context(|| {
        format!(
            "the {} run of {} stopped",
            method.name(),
            args.model.display()
        )
    })?;

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))?;
    let csv = args.out.join("states.csv");
    write_states_csv(&csv, &model, &samples)
        .with_context(|| format!("cannot write {}", csv.display()))?;
    let mut written = vec![csv.display().to_string()];
    if !args.no_plots {
        written.extend(crate::plots::zero_order_figures(
            &args.out, &model, &samples,
        )?);
    }

    if !quiet {
        let last = samples.last().expect("the grid has at least one point");
        println!(
            "flexmb: {} ({} bodies), solution zero, {} over [0, {t_end}] s",
            model.name,
            model.bodies.len(),
            method.name()
        );
        println!("final angles at t = {} s (deg):", last.t);
        for (b, st) in model.bodies.iter().zip(&last.bodies) {
            let d = st.theta.map(f64::to_degrees);
            println!(
                "  {:<12} theta = [{:>10.4}, {:>10.4}, {:>10.4}]",
                b.name, d.x, d.y, d.z
            );
        }
        let err = match stats.max_error_estimate {
            Some(e) => format!("{e:.3} (normalized by rtol = {rtol:.1e}, atol = {atol:.1e})"),
            None => format!("n/a (fixed step dt = {dt})"),
        };
        println!(
            "steps: {} accepted, {} rejected, {} rhs evaluations; step size in [{:.3e}, {:.3e}] s",
            stats.steps, stats.rejected, stats.rhs_evals, stats.h_min, stats.h_max
        );
        println!("largest local error estimate: {err}");
        println!("wall time: {:.3} s", wall.as_secs_f64());
        println!("wrote: {}", written.join(", "));
    }
    Ok(())
}

/// The `states.csv` header: `t`, then per body `R.x..z`, `theta.1..3`, `V.x..z`, `omega.x..z`.
pub fn states_header(model: &Model) -> Vec<String> {
    let mut h = vec!["t".to_string()];
    for b in &model.bodies {
        for q in ["R.x", "R.y", "R.z", "theta.1", "theta.2", "theta.3"] {
            h.push(format!("{}.{q}", b.name));
        }
        for q in ["V.x", "V.y", "V.z", "omega.x", "omega.y", "omega.z"] {
            h.push(format!("{}.{q}", b.name));
        }
    }
    h
}

fn write_states_csv(path: &Path, model: &Model, samples: &[Sample]) -> Result<()> {
    let mut out = String::new();
    out.push_str(&states_header(model).join(","));
    out.push('\n');
    for s in samples {
        let mut row = vec![s.t];
        for b in &s.bodies {
            row.extend(
                b.r.iter()
                    .chain(b.theta.iter())
                    .chain(b.v.iter())
                    .chain(b.omega.iter()),
            );
        }
        let cells: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(path, out)?;
    Ok(())
}

/// `flexmb check MODEL`: validates the file and prints the bodies with their integrals.
pub fn check(path: &Path) -> Result<()> {
    let model = Model::from_file(path)?;
    let mut s = String::new();
    writeln!(s, "{}: model `{}` is valid", path.display(), model.name)?;
    for b in &model.bodies {
        let ig = Integrals::of_body(b);
        let parent = match b.parent {
            Some(p) => format!(
                "hinged to `{}` at [{:.4}, {:.4}, {:.4}] m",
                model.bodies[p].name, b.hinge.x, b.hinge.y, b.hinge.z
            ),
            None => "root".to_string(),
        };
        let kind = match &b.kind {
            BodyKind::Beam(bm) => format!(
                "beam, l = {} m, {} elastic coordinates",
                bm.length,
                bm.n_q()
            ),
            BodyKind::Rigid(_) => "rigid".to_string(),
        };
        writeln!(
            s,
            "  {:<12} {kind}; m = {:.6} kg, S0 = [{:.4}, {:.4}, {:.4}] kg m; {parent}",
            b.name, ig.mass, ig.s0.x, ig.s0.y, ig.s0.z
        )?;
    }
    writeln!(
        s,
        "  {} torquer(s), {} actuator(s); t_end = {} s, output every {} s, integrator {}",
        model.torquers.len(),
        model.actuators.len(),
        model.simulation.t_end,
        model.simulation.output_step,
        model.simulation.integrator.name()
    )?;
    print!("{s}");
    Ok(())
}
