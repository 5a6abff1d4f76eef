//! `flexmb check`: validates a model file, prints what it describes and which solutions run on
//! generated code, and refuses a file whose every run stops at its first right-hand side.

use crate::summary::counted;
use anyhow::{Context, Result};
use flexmb_runtime::control::modes::{self, Verdict};
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::model::{BodyKind, ControlLaw, FirstOrderForm, Model};
use flexmb_runtime::solution::{self, Options, SolutionKind};
use std::fmt::Write as _;
use std::path::Path;

/// `flexmb check MODEL`: validates the file and prints the bodies with their integrals.
pub fn check(path: &Path) -> Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (s, refused) = report(&text, path)?;
    print!("{s}");
    refused
}

/// What `flexmb check` prints of the model `text` (read from `path`, which it names), and
/// whether some solution stops at its first right-hand side (the error says which). The outer
/// error: the model does not read.
pub fn report(text: &str, path: &Path) -> Result<(String, Result<()>)> {
    let model = Model::from_str(text, path)?;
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
            BodyKind::Modal(m) => format!(
                "modal, {} nodes, {} from {}",
                m.nodes.len(),
                counted(m.n_q(), "mode", "modes"),
                m.file.display()
            ),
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
        if let BodyKind::Beam(bm) = &b.kind {
            writeln!(
                s,
                "  {:<12} {}; natural frequencies clamped at its origin \
                 (the Ritz values of its functions): {}{}",
                "",
                match (flexmb_runtime::plausible::slenderness(bm), &bm.table) {
                    (Some(s), _) => format!("slenderness l/d = {}", sig(s)),
                    (None, Some(t)) => format!(
                        "section tabulated at {} points (mean rho A {} kg/m)",
                        t.xi.len(),
                        sig(bm.density)
                    ),
                    (None, None) => String::new(),
                },
                frequencies(&ig.natural_frequencies(), 6),
                damping(&bm.damping_ratio)
            )?;
        }
        if let BodyKind::Modal(m) = &b.kind {
            let zeta: Vec<f64> = m.modes.iter().map(|x| x.damping).collect();
            writeln!(
                s,
                "  {:<12} natural frequencies clamped at its origin (its file's modes, from the \
                 nodes' masses and K = diag(omega^2 mu)): {}{}; tip node `{}`",
                "",
                frequencies(&ig.natural_frequencies(), 6),
                damping(if zeta.iter().all(|&z| z == 0.0) {
                    &[]
                } else {
                    &zeta
                }),
                m.nodes[m.tip].name
            )?;
        }
    }
    match modes::initial_modes(&model) {
        Ok(sp) => writeln!(
            s,
            "  modes at the initial state (free-joint linearization, control off): {} \
             eigenvalues at zero (rigid-body motions){}; elastic: {}",
            sp.at_zero,
            if sp.rigid.is_empty() {
                String::new()
            } else {
                format!(", {} more rigid-body motions", sp.rigid.len())
            },
            frequencies(
                &sp.elastic
                    .iter()
                    .map(|m| m.eigenvalue.im)
                    .collect::<Vec<_>>(),
                8
            )
        )?,
        Err(e) => writeln!(s, "  modes at the initial state: not computed ({e})")?,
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
    let g = model.simulation.gravity;
    if g != nalgebra::Vector3::zeros() {
        writeln!(
            s,
            "  gravity [{}, {}, {}] m/s^2 (inertial axes) on every mass element",
            sig(g.x),
            sig(g.y),
            sig(g.z)
        )?;
    }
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
    for w in flexmb_runtime::plausible::warnings(&model) {
        writeln!(s, "  warning: {}: {}", w.place, w.message)?;
    }
    feedback(&model, &mut s)?;
    // Which solutions `simulate` steps on generated code by default.
    let (mut have, mut why) = (Vec::new(), Vec::new());
    for kind in crate::generated::SOLUTIONS {
        let name = match kind {
            SolutionKind::Zero => "zero".to_string(),
            SolutionKind::Perturbed => match model.simulation.first_order {
                FirstOrderForm::Paper => "perturbed (paper's form)".to_string(),
                FirstOrderForm::FreeJoint => "perturbed (free joint)".to_string(),
            },
            SolutionKind::Nonlinear => "nonlinear".to_string(),
        };
        match crate::generated::code_for(&model, &text, kind, None) {
            // The structure that serves this file, where it is another file's.
            Ok(f) if flexmb_runtime::generated::source_hash(&text) != f.source_hash() => {
                have.push(format!("{name} (the code built from {})", f.source()))
            }
            Ok(_) => have.push(name),
            Err(e) => why.push((name, crate::generated::reason_only(&e).to_string())),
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
        return Ok((s, Ok(())));
    }
    let list: Vec<String> = refused
        .iter()
        .map(|(name, why)| format!("  {name}: {why}"))
        .collect();
    let refused = anyhow::anyhow!(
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
    );
    Ok((s, Err(refused)))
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

/// `v` to 4 significant digits.
fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    if (1e-3..1e7).contains(&v.abs()) {
        let f = format!("{v:.digits$}");
        if f.contains('.') {
            f.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            f
        }
    } else {
        format!("{v:.3e}")
    }
}

/// A beam's modal damping ratios as words (empty for an undamped beam): one ratio, or the
/// ratio of each mode in the order of the frequencies.
fn damping(zeta: &[f64]) -> String {
    match zeta {
        [] => String::new(),
        [z, rest @ ..] if rest.iter().all(|r| r == z) => {
            format!("; damping ratio {} in every mode", sig(*z))
        }
        _ => format!(
            "; damping ratios {} by mode",
            zeta.iter().map(|&z| sig(z)).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// Circular frequencies `w` (rad/s) in Hz, the first `n` and how many more up to which.
fn frequencies(w: &[f64], n: usize) -> String {
    if w.is_empty() {
        return "none".into();
    }
    let hz: Vec<String> = (w.iter().take(n))
        .map(|w| sig(w / std::f64::consts::TAU))
        .collect();
    let more = if w.len() > n {
        format!(
            " (and {} more up to {} Hz)",
            w.len() - n,
            sig(w[w.len() - 1] / std::f64::consts::TAU)
        )
    } else {
        String::new()
    };
    format!("{} Hz{more}", hz.join(", "))
}

/// The feedback law's closed loop on both first-order forms (`control::modes`): whether a mode
/// grows, which, how fast and when; and whether the forms agree.
fn feedback(model: &Model, s: &mut String) -> Result<()> {
    let law = match model.control.law {
        ControlLaw::None => return Ok(()),
        _ if !model.control.enabled || model.actuators.is_empty() => return Ok(()),
        ControlLaw::DirectVelocityFeedback => format!(
            "direct velocity feedback (87), gain {} N s/m",
            sig(model.control.gain)
        ),
        ControlLaw::Lqr => format!(
            "the LQR, designed on the {} form as a run designs it (on the free-joint \
             linearization: its gain on the nonlinear deviation, as the nonlinear run applies it)",
            match model.simulation.first_order {
                FirstOrderForm::Paper => "paper's",
                FirstOrderForm::FreeJoint => "free-joint",
            }
        ),
    };
    let verdict = |form| -> Result<Verdict> {
        modes::closed_loop(model, form)
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .context("no feedback law to analyse")
    };
    let (free, paper) = (
        verdict(FirstOrderForm::FreeJoint)?,
        verdict(FirstOrderForm::Paper)?,
    );
    let t_end = model.simulation.t_end;
    writeln!(
        s,
        "  feedback: {law}; closed-loop eigenvalues of the free-joint linearization (the exact \
         linearization of the nonlinear model), frozen at {} times over 0-{} s of the \
         maneuver (force limits left out):",
        free.times.len(),
        sig(t_end)
    )?;
    describe(&free, s)?;
    let verdict_of = |v: &Verdict| {
        if v.stable() {
            "stable".to_string()
        } else {
            let g = &v.growing()[0];
            format!(
                "unstable ({} growing at up to {} 1/s)",
                band(g.frequency_hz),
                sig(g.growth)
            )
        }
    };
    if free.disagrees(&paper) {
        writeln!(
            s,
            "    the paper's form (59) DISAGREES: it calls the loop {}, the free-joint form {}; \
             the nonlinear run follows the free-joint form",
            verdict_of(&paper),
            verdict_of(&free)
        )?;
    } else {
        writeln!(
            s,
            "    the paper's form (59) agrees: {}",
            verdict_of(&paper)
        )?;
    }
    Ok(())
}

/// A frequency range (Hz) as words: `at 3.2-4 Hz`, or `without oscillating` at 0.
fn band((lo, hi): (f64, f64)) -> String {
    if hi == 0.0 {
        "without oscillating".into()
    } else if sig(lo) == sig(hi) {
        format!("at {} Hz", sig(lo))
    } else {
        format!("at {}-{} Hz", sig(lo), sig(hi))
    }
}

/// What a verdict says: at the initial state, then along the maneuver.
fn describe(v: &Verdict, s: &mut String) -> Result<()> {
    let first = &v.closed[0];
    let slowest = (first.elastic.iter()).max_by(|a, b| a.growth().total_cmp(&b.growth()));
    match (first.growing().count(), slowest) {
        (0, Some(m)) => writeln!(
            s,
            "    at the initial state: stable; the least damped mode {} Hz ({}) decays at {} 1/s",
            sig(m.frequency_hz()),
            m.dominant,
            sig(-m.growth())
        )?,
        (0, None) => writeln!(s, "    at the initial state: no elastic mode")?,
        (n, _) => writeln!(
            s,
            "    at the initial state: UNSTABLE, {n} elastic mode(s) grow: {}",
            (first.growing())
                .map(|m| format!(
                    "{} Hz ({}) at {} 1/s",
                    sig(m.frequency_hz()),
                    m.dominant,
                    sig(m.growth())
                ))
                .collect::<Vec<_>>()
                .join(", ")
        )?,
    }
    let growing = v.growing();
    if growing.is_empty() {
        writeln!(s, "    along the maneuver: stable at every time")?;
        return Ok(());
    }
    for g in &growing {
        let spans: Vec<String> = (g.spans.iter())
            .map(|(a, b)| {
                if a == b {
                    sig(*a)
                } else {
                    format!("{}-{}", sig(*a), sig(*b))
                }
            })
            .collect();
        let what = if g.significant() {
            "UNSTABLE"
        } else {
            "not significant"
        };
        writeln!(
            s,
            "    along the maneuver: {what}: modes {} ({}) grow at up to {} 1/s at t = {} s, \
             amplitude x{} over those times{}{}",
            band(g.frequency_hz),
            g.dominant.join(", "),
            sig(g.growth),
            spans.join(", "),
            sig(g.amplification),
            if g.at_end {
                " and still growing at the end (without bound after the maneuver)"
            } else {
                ""
            },
            if g.by_the_law {
                "; the law causes it (without it they do not grow)"
            } else {
                "; they grow without the law too"
            }
        )?;
    }
    Ok(())
}
