//! `flexmb check`: validates a model file, prints what it describes and which solutions run on
//! generated code, and refuses a file whose every run stops at its first right-hand side.

use crate::summary::counted;
use anyhow::{bail, Context, Result};
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::model::{BodyKind, FirstOrderForm, Model};
use flexmb_runtime::solution::{self, Options, SolutionKind};
use std::fmt::Write as _;
use std::path::Path;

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
            None if b.fixed => "root, fixed".to_string(),
            None => "root".to_string(),
        };
        let kind = match &b.kind {
            BodyKind::Beam(bm) => format!(
                "beam, l = {} m, {}",
                flexmb_runtime::integrate::short(bm.length),
                counted(bm.n_q(), "elastic coordinate", "elastic coordinates")
            ),
            BodyKind::Rigid(_) => "rigid".to_string(),
        };
        // Fixed decimals where they read well, else exponent form (a 1e-300 kg mass printed as
        // 0.000000 and a 1e200 m beam with 200 digits).
        let num = |v: f64, d: usize| {
            if v == 0.0 || (1e-3..1e7).contains(&v.abs()) {
                format!("{v:.d$}")
            } else {
                format!("{v:.d$e}")
            }
        };
        writeln!(
            s,
            "  {:<12} {kind}; m = {} kg, S0 = [{}, {}, {}] kg m; {parent}",
            b.name,
            num(ig.mass, 6),
            num(ig.s0.x, 4),
            num(ig.s0.y, 4),
            num(ig.s0.z, 4)
        )?;
    }
    writeln!(
        s,
        "  {} torquer(s), {} actuator(s); t_end = {} s, output every {} s, integrator {}",
        model.torquers.len(),
        model.actuators.len(),
        flexmb_runtime::integrate::short(model.simulation.t_end),
        flexmb_runtime::integrate::short(model.simulation.output_step),
        model.simulation.integrator.name()
    )?;
    if let Some(p) = &model.prescribed {
        writeln!(
            s,
            "  prescribed: `{}` rotates about its body z axis as {} (translation held)",
            model.bodies[p.body].name, p.rotation
        )?;
    }
    if model.simulation.geometric_stiffening {
        writeln!(s, "  geometric (centrifugal) stiffening of the beams: on")?;
    }
    // Which solutions `simulate` steps on generated code by default.
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (mut have, mut why) = (Vec::new(), Vec::new());
    for kind in flexmb::generated::SOLUTIONS {
        let name = match kind {
            SolutionKind::Zero => "zero".to_string(),
            SolutionKind::Perturbed => match model.simulation.first_order {
                FirstOrderForm::Paper => "perturbed (paper's form)".to_string(),
                FirstOrderForm::FreeJoint => "perturbed (free joint)".to_string(),
            },
            SolutionKind::Nonlinear => "nonlinear".to_string(),
        };
        match flexmb::generated::code_for(&model, &text, kind, None) {
            // The structure that serves this file, where it is another file's.
            Ok(f) if flexmb_runtime::generated::source_hash(&text) != f.source_hash() => {
                have.push(format!("{name} (the code built from {})", f.source()))
            }
            Ok(_) => have.push(name),
            Err(e) => why.push((name, flexmb::generated::reason_only(&e).to_string())),
        }
    }
    if !have.is_empty() {
        writeln!(
            s,
            "  generated code (what `simulate` steps without --path): {}",
            have.join(", ")
        )?;
    }
    // One line per reason (a file without code gives the same one for every solution).
    while let Some((_, reason)) = why.first().cloned() {
        let (same, rest): (Vec<_>, Vec<_>) = why.into_iter().partition(|(_, r)| *r == reason);
        let names: Vec<String> = same.into_iter().map(|(n, _)| n).collect();
        writeln!(s, "  generic path only for {}: {reason}", names.join(", "))?;
        why = rest;
    }
    let refused = initial_refusals(&model);
    if refused.is_empty() {
        writeln!(
            s,
            "  initial state: every solution (zero, perturbed, nonlinear) evaluates its first \
             right-hand side"
        )?;
        print!("{s}");
        return Ok(());
    }
    print!("{s}");
    let list: Vec<String> = refused
        .iter()
        .map(|(name, why)| format!("  {name}: {why}"))
        .collect();
    bail!(
        "{}: the file parses, but a run of {} stops at its first right-hand side (t = 0, the \
         file's initial state, generic path, control off):\n{}\n  fix: change what the message \
         names (the `initial` state of a body, or data the solution cannot take)",
        path.display(),
        refused
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        list.join("\n")
    )
}

/// The solutions whose first right-hand side (generic path, control off, at t = 0 on the
/// model's initial state) fails or is not finite, each with why: what `check` reports, so that
/// a file every run of which stops at t = 0 (an initial deflection larger than its beam, the
/// angle singularity at theta.2 = 90 deg, an extreme length) is not called valid.
fn initial_refusals(model: &Model) -> Vec<(String, String)> {
    let off = Options {
        control: Some(false),
        ..Options::default()
    };
    let mut out = Vec::new();
    for (kind, name) in [
        (SolutionKind::Zero, "zero"),
        (SolutionKind::Perturbed, "perturbed"),
        (SolutionKind::Nonlinear, "nonlinear"),
    ] {
        let sol = solution::Solution::new(model, kind, &off);
        let mut d = sol.dynamics;
        let x = sol.x0.as_slice();
        let mut dx = vec![0.0; x.len()];
        let stop = d
            .breakpoints()
            .into_iter()
            .filter(|&b| b > 0.0)
            .fold(model.simulation.t_end, f64::min);
        d.begin_segment(0.0, stop);
        let why = match d.rhs(0.0, x, &mut dx) {
            Err(e) => Some(e.to_string()),
            Ok(()) => dx
                .iter()
                .position(|v| !v.is_finite())
                .map(|i| format!("the rate of `{}` is {} at t = 0", d.state_name(i), dx[i])),
        };
        if let Some(why) = why {
            out.push((name.to_string(), why));
        }
    }
    out
}
