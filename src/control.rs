//! `flexmb control MODEL`: the feedback comparison of issue 6 on a model with `[control.lqr]`.
//!
//! Runs the perturbed solution (and with `--nonlinear` the nonlinear one) with the actuators
//! off, with direct velocity feedback (eq. 87), with the LQR alone and with the LQR and its
//! disturbance feedforward, every controlled run at the model's `[control] force_limit`; prints
//! the elastic energy at the end of the maneuver (the last torque switch) and at the end, the
//! mean and largest strain energy after the maneuver (the frame-independent measure, see
//! `lqr::strain_energy`), the frozen-coefficient closed-loop eigenvalues of the design, and
//! writes `DIR/control_energy.csv`, `DIR/control_strain_energy.csv` and
//! `DIR/elastic_energy.{png,svg}`.

use crate::plots::{line_chart, Series};
use anyhow::{anyhow, bail, Context, Result};
use flexmb_runtime::integrate::{integrate, output_grid, Settings};
use flexmb_runtime::lqr;
use flexmb_runtime::model::{ControlLaw, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use plotters::style::RGBColor;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct ControlArgs {
    /// Model file with `[control] law = "lqr"` and `[control.lqr]`, e.g. models/control/three_beam_lqr.toml.
    pub model: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// End time, s (default: the model file's).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Also run the nonlinear model with direct velocity feedback and with LQR + feedforward.
    #[arg(long)]
    pub nonlinear: bool,
    /// Print nothing but errors and the results.
    #[arg(long, short)]
    pub quiet: bool,
}

/// One case of the comparison.
struct Case {
    label: &'static str,
    kind: SolutionKind,
    model: Model,
}

/// Elastic energy on the sampling grid, and the wall time.
struct Outcome {
    energy: Vec<f64>,
    /// Strain energy `1/2 q^T K q` on the same grid (the frame-independent measure).
    strain: Vec<f64>,
    wall: f64,
}

fn run_case(case: &Case, grid: &[f64]) -> Result<Outcome> {
    let start = Instant::now();
    let sol = Solution::try_new(&case.model, case.kind, &Options::default())
        .map_err(|e| anyhow!("{}: LQR design: {e}", case.label))?;
    let Solution {
        mut dynamics,
        observer,
        x0,
        ..
    } = sol;
    let nl = Nonlinear::new(&case.model);
    let s = &case.model.simulation;
    let settings = Settings::new(s.integrator, s.rtol, s.atol, s.dt);
    let mut energy = Vec::with_capacity(grid.len());
    let mut strain = Vec::with_capacity(grid.len());
    integrate(
        dynamics.as_mut(),
        x0.as_slice(),
        grid,
        &settings,
        &mut |_, x| {
            let snap = observer.snapshot(x);
            energy.push(lqr::elastic_energy(&nl, &snap));
            strain.push(lqr::strain_energy(&nl, &snap));
            Ok(())
        },
    )
    .map_err(|e| anyhow!("{} ({:?}): {e}", case.label, case.kind))?;
    Ok(Outcome {
        energy,
        strain,
        wall: start.elapsed().as_secs_f64(),
    })
}

pub fn run(args: &ControlArgs) -> Result<()> {
    let mut model = Model::from_file(&args.model).map_err(|e| anyhow!("{e}"))?;
    if model.lqr.is_none() {
        bail!(
            "{}: `flexmb control` needs `[control] law = \"lqr\"` and a `[control.lqr]` table \
             (see docs/model-format.md)",
            args.model.display()
        );
    }
    if let Some(t) = args.t_end {
        if !(t > 0.0 && t.is_finite()) {
            bail!("--t-end must be positive, got {t}");
        }
        model.simulation.t_end = t;
        if let Some(w) = model.lqr.as_mut() {
            w.horizon = w.horizon.map(|h| h.min(t));
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let t_end = model.simulation.t_end;
    let grid = output_grid(t_end, 0.01);
    // End of the maneuver: the last torque switch inside the run.
    let maneuver_end = Solution::new(&model, SolutionKind::Zero, &Options::default())
        .dynamics
        .breakpoints()
        .into_iter()
        .filter(|&b| b < t_end)
        .fold(0.0, f64::max);
    let i_end = grid
        .iter()
        .position(|&t| t >= maneuver_end - 1e-12)
        .unwrap_or(grid.len() - 1);

    let with = |law: ControlLaw, ff: bool, on: bool| {
        let mut m = model.clone();
        m.control.law = law;
        m.control.enabled = on;
        if let Some(w) = m.lqr.as_mut() {
            w.feedforward = ff;
        }
        if law != ControlLaw::Lqr {
            m.lqr = None;
        }
        m
    };
    let p = SolutionKind::Perturbed;
    let mut cases = vec![
        Case {
            label: "off",
            kind: p,
            model: with(ControlLaw::None, false, false),
        },
        Case {
            label: "dvf",
            kind: p,
            model: with(ControlLaw::DirectVelocityFeedback, false, true),
        },
        Case {
            label: "lqr",
            kind: p,
            model: with(ControlLaw::Lqr, false, true),
        },
        Case {
            label: "lqr_ff",
            kind: p,
            model: with(ControlLaw::Lqr, true, true),
        },
    ];
    if args.nonlinear {
        let n = SolutionKind::Nonlinear;
        cases.push(Case {
            label: "nonlinear_dvf",
            kind: n,
            model: with(ControlLaw::DirectVelocityFeedback, false, true),
        });
        cases.push(Case {
            label: "nonlinear_lqr_ff",
            kind: n,
            model: with(ControlLaw::Lqr, true, true),
        });
    }
    if !args.quiet {
        eprintln!(
            "running {} cases over {t_end} s on 2 threads (the perturbed ones take ~2.5 s per simulated s)",
            cases.len()
        );
    }
    // Two at a time (this machine has two cores).
    let mut outcomes: Vec<Option<Result<Outcome>>> = (0..cases.len()).map(|_| None).collect();
    for (chunk, out) in cases.chunks(2).zip(outcomes.chunks_mut(2)) {
        std::thread::scope(|sc| {
            let hs: Vec<_> = chunk
                .iter()
                .map(|c| sc.spawn(|| run_case(c, &grid)))
                .collect();
            for (h, o) in hs.into_iter().zip(out.iter_mut()) {
                *o = Some(h.join().unwrap_or_else(|_| Err(anyhow!("a run panicked"))));
            }
        });
    }
    let outcomes: Vec<Outcome> = outcomes
        .into_iter()
        .map(|o| o.unwrap_or_else(|| Err(anyhow!("a run did not start"))))
        .collect::<Result<_>>()?;

    let limit = model
        .force_limit
        .map_or("none".to_string(), |l| format!("{l} N"));
    println!(
        "{}: elastic energy (J), force limit {limit}, end of maneuver t = {:.2} s",
        model.name, grid[i_end]
    );
    println!(
        "{:<18} {:>14} {:>14} {:>16} {:>16} {:>10}",
        "case", "E_el(maneuver)", "E_el(t_end)", "mean U_strain", "max U_strain", "wall s"
    );
    // NOTE: `E_el` counts the elastic rates' kinetic energy in the body axes, which a nearly
    // dependent basis inflates (see `lqr::strain_energy`); the strain energy after the maneuver
    // (mean and largest over [end of maneuver, t_end]) is the measure to compare laws by.
    for (c, o) in cases.iter().zip(&outcomes) {
        let after = &o.strain[i_end..];
        let mean = after.iter().sum::<f64>() / after.len() as f64;
        let max = after.iter().fold(0.0f64, |m, v| m.max(*v));
        println!(
            "{:<18} {:>14.4e} {:>14.4e} {:>16.4e} {:>16.4e} {:>10.1}",
            c.label,
            o.energy[i_end],
            o.energy[o.energy.len() - 1],
            mean,
            max,
            o.wall
        );
    }

    // Frozen-coefficient eigenvalues of the design (with feedforward, the model's setting).
    let design_model = with(ControlLaw::Lqr, true, true);
    let mut fo = flexmb_runtime::first_order::FirstOrder::new(
        &design_model,
        design_model.simulation.first_order,
    );
    let design = lqr::design(&mut fo, &design_model).map_err(|e| anyhow!("LQR design: {e}"))?;
    let at: Vec<f64> = [0.5 * maneuver_end, maneuver_end + 0.5, t_end - 0.5]
        .into_iter()
        .filter(|&t| t > 0.0 && t < t_end)
        .collect();
    print!("{}", lqr::frozen_report(&design, &at, 0.1));

    let csv = args.out.join("control_energy.csv");
    let mut f =
        std::fs::File::create(&csv).with_context(|| format!("cannot write {}", csv.display()))?;
    let head: Vec<&str> = cases.iter().map(|c| c.label).collect();
    writeln!(f, "t,{}", head.join(","))?;
    for (i, t) in grid.iter().enumerate() {
        let row: Vec<String> = outcomes
            .iter()
            .map(|o| format!("{:.9e}", o.energy[i]))
            .collect();
        writeln!(f, "{t},{}", row.join(","))?;
    }
    let strain_csv = args.out.join("control_strain_energy.csv");
    let mut f = std::fs::File::create(&strain_csv)
        .with_context(|| format!("cannot write {}", strain_csv.display()))?;
    writeln!(f, "t,{}", head.join(","))?;
    for (i, t) in grid.iter().enumerate() {
        let row: Vec<String> = outcomes
            .iter()
            .map(|o| format!("{:.9e}", o.strain[i]))
            .collect();
        writeln!(f, "{t},{}", row.join(","))?;
    }
    let color = |label: &str| {
        if label.ends_with("lqr_ff") {
            RGBColor(44, 160, 44)
        } else if label.ends_with("lqr") {
            RGBColor(31, 119, 180)
        } else if label.ends_with("dvf") {
            RGBColor(214, 39, 40)
        } else {
            RGBColor(120, 120, 120)
        }
    };
    let series: Vec<Series> = cases
        .iter()
        .zip(&outcomes)
        .map(|(c, o)| Series {
            label: Some(
                c.label
                    .replace('_', " + ")
                    .replace("lqr + ff", "lqr + feedforward"),
            ),
            color: color(c.label),
            dashed: c.kind == SolutionKind::Nonlinear,
            points: grid.iter().copied().zip(o.energy.iter().copied()).collect(),
        })
        .collect();
    let files = line_chart(
        &args.out.join("elastic_energy"),
        &format!(
            "{}: elastic energy, actuator force limit {limit} (dashed: nonlinear)",
            model.name
        ),
        "t (s)",
        "elastic energy (J)",
        &series,
    )?;
    println!(
        "wrote {}, {} and {}",
        csv.display(),
        strain_csv.display(),
        files.join(", ")
    );
    Ok(())
}
