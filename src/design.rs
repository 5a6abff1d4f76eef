//! `flexmb design MODEL --out DIR`: the minimum-time bang-bang maneuver of the model's
//! `[maneuver]` (zero-order problem, `flexmb_runtime::maneuver`), checked by Pontryagin's
//! conditions and by shorter times, a smoothed profile of the same duration, and the residual
//! vibration each leaves in the full nonlinear model.
//!
//! Writes into DIR: `maneuver.toml` and `maneuver_smooth.toml` (the model file with the designed
//! profile in place of the torquer's), `summary.txt`, `switching_function.csv` (+ PNG/SVG) and
//! `residual_vibration.csv` (+ PNG/SVG).

use crate::cli::DesignArgs;
use crate::cli::PathArg;
use crate::plots::{line_chart, Series};
use anyhow::{anyhow, bail, Context, Result};
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::generated::{source_hash, SceneFactory};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::maneuver::{self, ManeuverDesign, PmpCheck, MISS_TOL};
use flexmb_runtime::model::file::RawModel;
use flexmb_runtime::model::{Interpolation, Model, Profile};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, SolutionKind};
use plotters::style::RGBColor;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The TOML inline table of a profile, full precision.
pub fn profile_toml(p: &Profile) -> String {
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match p {
        // The file's profile: the inputs are set from outside, not written.
        Profile::Input { base, .. } => profile_toml(base),
        Profile::Switched {
            amplitude,
            switches,
            end,
        } => format!(
            "{{ kind = \"switched\", amplitude = {amplitude:?}, switches = [{}], end = {end:?} }}",
            list(switches)
        ),
        Profile::VersineSwitched {
            amplitude,
            switches,
            end,
            ramp,
        } => format!(
            "{{ kind = \"versine_switched\", amplitude = {amplitude:?}, switches = [{}], end = \
             {end:?}, ramp = {ramp:?} }}",
            list(switches)
        ),
        Profile::Table {
            t,
            value,
            interpolation,
        } => format!(
            "{{ kind = \"table\", t = [{}], value = [{}], interpolation = \"{}\" }}",
            list(t),
            list(value),
            match interpolation {
                Interpolation::Hold => "hold",
                Interpolation::Linear => "linear",
            }
        ),
        Profile::BangBang {
            amplitude,
            switch,
            end,
        } => format!(
            "{{ kind = \"bang_bang\", amplitude = {amplitude:?}, switch = {switch:?}, end = \
             {end:?} }}"
        ),
    }
}

/// `text` with the profile of torquer `i` (declaration order) replaced by `profile`.
pub fn with_profile(text: &str, path: &Path, i: usize, profile: &Profile) -> Result<String> {
    let raw: RawModel = toml::from_str(text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let span = raw
        .torquer
        .get(i)
        .and_then(|t| t.get_ref().profile.as_ref())
        .map(|p| p.span())
        .ok_or_else(|| anyhow!("{}: torquer {i} has no profile", path.display()))?;
    Ok(format!(
        "{}{}{}",
        &text[..span.start],
        profile_toml(profile),
        &text[span.end..]
    ))
}

/// Residual vibration of one run of the nonlinear model.
struct Vibration {
    t: Vec<f64>,
    /// Total energy, kinetic + strain (J): after the maneuver (no input, control off) all of it
    /// is residual motion since the target is rest.
    total: Vec<f64>,
    /// `total` plus gravity's potential: what is conserved after the maneuver without damping
    /// (its drift checks the run). Gravity's potential is absolute (it depends on where the
    /// origin is), so it stays out of `total`.
    conserved: Vec<f64>,
    /// Strain energy `1/2 q^T K q`, all bodies (J).
    strain: Vec<f64>,
    /// Largest |q_k| of any body at each output time (m).
    max_q: Vec<f64>,
    wall: f64,
    steps: usize,
}

/// The generated nonlinear scene of the model file a design started from (`model`, read from
/// `text`) under the default path or `--path generated`, or `None` with the reason: the residual
/// vibration then runs on the generic path, as the shooting does.
fn vibration_scene(
    path: Option<PathArg>,
    model: &Model,
    text: &str,
) -> (Option<&'static (dyn SceneFactory + Sync)>, String) {
    match path {
        Some(PathArg::Generic) => (None, "generic path (--path generic)".to_string()),
        Some(PathArg::Generated) | None => match crate::generated::find(&model.name) {
            Some(f) if source_hash(text) == f.source_hash() => {
                (Some(f), "generated path".to_string())
            }
            Some(f) => (
                None,
                format!(
                    "generic path (the generated code for model `{}` was built from {}, which \
                     differs from {})",
                    model.name,
                    f.source(),
                    model.source.display()
                ),
            ),
            None => (
                None,
                format!(
                    "generic path (there is no generated code for model `{}`)",
                    model.name
                ),
            ),
        },
    }
}

/// The residual vibration of `model` (the design's model with a new torque profile) over
/// `[0, t_end]`, on `scene` (the original file's generated scene: the same scene, only the
/// torque profile, which stays in Rust, differs) or else the generic path.
fn vibration(
    model: &Model,
    scene: Option<&'static (dyn SceneFactory + Sync)>,
    t_end: f64,
) -> Result<Vibration> {
    let nl = Nonlinear::new(model);
    let opts = Options {
        control: Some(false),
        ..Options::default()
    };
    let mut dynamics: Box<dyn Dynamics> = match scene {
        None => {
            flexmb_runtime::solution::Solution::new(model, SolutionKind::Nonlinear, &opts).dynamics
        }
        Some(f) => f.dynamics(model, &opts).map_err(|e| anyhow!(e))?,
    };
    let x0 = nl.initial_state(model);
    let grid = output_grid(t_end, 0.01);
    let settings = Settings::new(IntegratorKind::Dop853, 1e-9, 1e-11, 1e-3);
    let mut out = Vibration {
        t: Vec::new(),
        total: Vec::new(),
        conserved: Vec::new(),
        strain: Vec::new(),
        max_q: Vec::new(),
        wall: 0.0,
        steps: 0,
    };
    let start = Instant::now();
    let stats = integrate(
        dynamics.as_mut(),
        x0.as_slice(),
        &grid,
        &settings,
        &mut |t, x| {
            let qmax = (0..nl.layout.n_bodies)
                .flat_map(|s| nl.slices(x, s).0.iter())
                .fold(0.0f64, |a, b| a.max(b.abs()));
            let (kinetic, strain) = nl.energy(x);
            out.t.push(t);
            out.total.push(kinetic + strain);
            out.conserved.push(kinetic + strain + nl.gravity_energy(x));
            out.strain.push(strain);
            out.max_q.push(qmax);
            Ok(())
        },
    )
    .map_err(|e| anyhow!("nonlinear run: {e}"))?;
    out.wall = start.elapsed().as_secs_f64();
    out.steps = stats.steps;
    Ok(out)
}

/// At `t >= t0`: `(mean total energy, its largest relative drift, largest strain energy,
/// largest |q|)`.
fn after(v: &Vibration, t0: f64) -> (f64, f64, f64, f64) {
    let idx: Vec<usize> = (0..v.t.len()).filter(|&i| v.t[i] >= t0 - 1e-12).collect();
    let n = idx.len().max(1) as f64;
    let mean = idx.iter().map(|&i| v.total[i]).sum::<f64>() / n;
    // The drift of what is conserved, relative to the energy of the residual motion.
    let c0 = idx.first().map_or(0.0, |&i| v.conserved[i]);
    (
        mean,
        idx.iter()
            .map(|&i| (v.conserved[i] - c0).abs() / mean.abs().max(1e-300))
            .fold(0.0, f64::max),
        idx.iter().map(|&i| v.strain[i]).fold(0.0, f64::max),
        idx.iter().map(|&i| v.max_q[i]).fold(0.0, f64::max),
    )
}

/// Tolerances of the verdict: sign changes within 0.1 % of `T` of the switches, `H` constant
/// to 1e-5 (relative).
const PMP_SWITCH_TOL: f64 = 1e-3;
const PMP_H_TOL: f64 = 1e-5;

/// The verdict and the figures of a Pontryagin check; `label` starts the verdict line
/// (`Pontryagin check` for the designed profile).
fn pmp_lines(p: &PmpCheck, d: &ManeuverDesign, names: &[String], label: &str) -> String {
    let mut s = String::new();
    let t_f = p.t.last().copied().unwrap_or(d.t_final);
    let passed = p.holds(PMP_SWITCH_TOL * t_f, PMP_H_TOL);
    let _ = writeln!(
        s,
        "{label}: {}",
        if passed && p.arc.is_some() {
            format!(
                "PASSED (S changes sign at the switches only and u = -M sign S on the bang arcs; \
                 on the free arc |S| <= {:.0e} max |S|, |u| < M and the generalized \
                 Legendre-Clebsch condition holds; H constant)",
                maneuver::ARC_S_TOL
            )
        } else if passed {
            "PASSED (S changes sign at the switches only, u = -M sign S everywhere, H constant)"
                .to_string()
        } else {
            let mut why = Vec::new();
            if p.sign_changes.len() != p.switches_checked || p.extra_sign_changes > 0 {
                why.push(format!(
                    "S changes sign {} times for {} switches",
                    p.sign_changes.len(),
                    p.switches_checked
                ));
            }
            if p.switch_offset > PMP_SWITCH_TOL * t_f {
                why.push(format!("a switch is {:.2e} s from S = 0", p.switch_offset));
            }
            if let Some((a, b)) = p.wrong_window {
                why.push(format!(
                    "u S > 0 (wrong sign) at {} grid points in [{a:.4}, {b:.4}] s, where |S| is \
                     at most {:.2e} of its peak{}",
                    p.wrong_sign,
                    p.wrong_peak,
                    if p.wrong_peak < 1e-2 {
                        ": S hovers about zero there, the signature of a singular arc (the \
                         minimum-time torque is not at the limit on it); no bang-bang profile \
                         meets the conditions, more switches only approach it"
                    } else {
                        ": a faster profile with more switches may exist"
                    }
                ));
            }
            if p.h_spread > PMP_H_TOL {
                why.push(format!("H varies by {:.2e}", p.h_spread));
            }
            if let Some(a) = &p.arc {
                if a.s_peak > maneuver::ARC_S_TOL {
                    why.push(format!(
                        "|S| reaches {:.2e} of its peak on the free arc (tolerance {:.0e})",
                        a.s_peak,
                        maneuver::ARC_S_TOL
                    ));
                }
                if a.u_peak >= 1.0 {
                    why.push("the torque reaches the limit on the free arc".into());
                }
                if a.glc.0 < 0.0 {
                    why.push(format!(
                        "the generalized Legendre-Clebsch condition fails ({:.2e})",
                        a.glc.0
                    ));
                }
            }
            format!("FAILED ({})", why.join("; "))
        }
    );
    let _ = writeln!(
        s,
        "  transversality: lambda(T) = sum nu_i grad g_i (coordinates without a target have \
         lambda(T) = 0), nu = {}",
        names
            .iter()
            .zip(&p.nu)
            .filter(|(_, v)| v.abs() > 1e-9)
            .map(|(n, v)| format!("{n}: {v:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "Pontryagin: {} independent end conditions seen by the torque (singular values {:?})",
        p.rank,
        p.singular_values
            .iter()
            .take(p.rank + 1)
            .map(|x| format!("{x:.3e}"))
            .collect::<Vec<_>>()
    );
    let _ = writeln!(
        s,
        "  switching function S = lambda^T b changes sign at {:?} s (designed switches {:?}); \
         largest offset {:.2e} s, {} other sign changes",
        p.sign_changes
            .iter()
            .map(|x| format!("{x:.6}"))
            .collect::<Vec<_>>(),
        d.switches
            .iter()
            .map(|x| format!("{x:.6}"))
            .collect::<Vec<_>>(),
        p.switch_offset,
        p.extra_sign_changes
    );
    let _ = writeln!(
        s,
        "  u = -M sign(S) at {} of {} grid points off the switches; smallest |S|/max|S| away \
         (> 2 % of T) from the switches {:.3}",
        p.t.len() - d.switches.len() - p.wrong_sign,
        p.t.len() - d.switches.len(),
        p.margin
    );
    let _ = writeln!(
        s,
        "  Hamiltonian lambda^T (f + b u) = -1 (lambda_0 = 1) to {:.2e} over [0, T]",
        p.h_spread
    );
    s
}

pub fn run(args: &DesignArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("cannot read {}", args.model.display()))?;
    let model = Model::from_str(&text, &args.model).map_err(|e| anyhow!("{e}"))?;
    if !(args.after >= 0.0 && args.after.is_finite()) {
        bail!("--after must be zero or more seconds, got {}", args.after);
    }
    if args.after > 1e4 {
        // The residual vibration's grid is 0.01 s: with the maneuver's own seconds, about 1e6
        // points at most.
        bail!(
            "--after {} s is longer than 1e4 s; give a shorter time after the maneuver",
            args.after
        );
    }
    if !(args.ramp_fraction >= 0.125 && args.ramp_fraction <= 0.5) {
        bail!(
            "--ramp-fraction must lie in [0.125, 0.5] (of the shortest bang-bang piece), got {}",
            args.ramp_fraction
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    // The shooting integrates the zero-order equations (57) thousands of times: on the model's
    // generated zero-order scene when there is one built from this file (the same equations,
    // checked against the generic path to 1e-12 in tests/generated.rs), else on the generic one.
    let generic = maneuver::Shooter::new(&model).map_err(|e| anyhow!(e))?;
    let (shooter, shooting_on) = match args.path {
        Some(PathArg::Generic) => (generic, "generic path (--path generic)".to_string()),
        Some(PathArg::Generated) | None => match crate::generated::zero_order_for(&model, &text) {
            Ok(run) => (
                generic.with_run(run).map_err(|e| anyhow!(e))?,
                "generated zero-order scene".to_string(),
            ),
            // Asked for by name: as `flexmb simulate --path generated`, an error, before the
            // design. (The zero order's code serves any file of its structure; the vibration's
            // scene, nonlinear or perturbed, may still fall back to the generic path.)
            Err(why) if args.path.is_some() => bail!("{}: {why}", args.model.display()),
            Err(why) => (
                generic,
                format!("generic path ({})", crate::generated::reason_only(&why)),
            ),
        },
    };
    let start = Instant::now();
    let (d, mut shooter) = maneuver::design_with(&model, shooter).map_err(|e| anyhow!(e))?;
    let design_wall = start.elapsed().as_secs_f64();
    let mut summary = String::new();
    let w = &mut summary;
    let tq = &model.torquers[shooter.torquer];
    let _ = writeln!(
        w,
        "model {}: minimum-time maneuver of torquer `{}` (limit {} N m), zero-order problem",
        model.name, tq.name, shooter.max_torque
    );
    let _ = writeln!(w, "end conditions: {}", shooter.names.join(", "));
    let _ = writeln!(w, "shooting on: {shooting_on}");
    for a in &d.attempts {
        // A piece that shrank to (nearly) nothing means the attempt is in effect a profile with
        // fewer switches: say so, or "3 switches reaches the target" misleads.
        let kept: Vec<usize> = (0..a.lengths.len())
            .filter(|&i| a.lengths[i] >= 1e-6 * a.t_final)
            .collect();
        let degenerate = a.lengths.len() - kept.len();
        // Pieces alternate in sign: a switch remains between kept neighbours of unlike parity.
        let effective = kept.windows(2).filter(|w| (w[1] - w[0]) % 2 == 1).count();
        let _ = writeln!(
            w,
            "  {} switches: {} (T = {:.6} s, largest miss {:.2e}){}",
            a.switches,
            if a.miss < MISS_TOL {
                "reaches the target"
            } else {
                "does not reach the target"
            },
            a.t_final,
            a.miss,
            if degenerate > 0 {
                format!(
                    "; {degenerate} of its pieces shorter than 1e-6 T: in effect {effective} \
                     switches"
                )
            } else {
                String::new()
            }
        );
    }
    let _ = writeln!(
        w,
        "designed: T = {:.9} s, amplitude {} N m first, switches at {:?} s",
        d.t_final,
        d.amplitude,
        d.switches
            .iter()
            .map(|x| format!("{x:.9}"))
            .collect::<Vec<_>>()
    );
    let _ = writeln!(
        w,
        "design: {} zero-order runs, {:.1} s",
        shooter.runs, design_wall
    );
    if model.simulation.t_end < d.t_final {
        let _ = writeln!(
            w,
            "warning: t_end = {} s of {} ends before the maneuver (T = {:.6} s), and the files \
             written here keep it: a run of them stops mid-maneuver; raise `[simulation] t_end` \
             to T or more (or run them with --t-end)",
            model.simulation.t_end,
            args.model.display(),
            d.t_final
        );
    }

    // The model file with the designed profile, read back and run: its own miss.
    let bang_text = with_profile(&text, &args.model, shooter.torquer, &d.profile())?;
    let bang_path = args.out.join("maneuver.toml");
    std::fs::write(&bang_path, &bang_text)?;
    let bang_model = Model::from_file(&bang_path).map_err(|e| anyhow!("{e}"))?;
    let written = bang_model.torquers[shooter.torquer].profile.clone();
    let miss = shooter.miss(&written, d.t_final).map_err(|e| anyhow!(e))?;
    let _ = writeln!(
        w,
        "zero-order run of {}: target missed by {:.2e} at most (tolerance {MISS_TOL:.0e}; DOP853 \
         rtol 1e-12)",
        bang_path.display(),
        miss.amax()
    );
    for (name, m) in shooter.names.iter().zip(miss.iter()) {
        let _ = writeln!(w, "    {name}: {m:+.2e}");
    }

    let pmp = maneuver::pmp_check(&shooter, &d, 2001).map_err(|e| anyhow!(e))?;
    // Where the bang-bang check shows the signature of a singular arc (u S > 0 only where |S|
    // hovers near zero), the bang-singular-bang design follows, and its check is the verdict.
    let singular_arc = !pmp.holds(PMP_SWITCH_TOL * d.t_final, PMP_H_TOL)
        && pmp.wrong_window.is_some()
        && pmp.wrong_peak < 1e-2;
    summary.push_str(&pmp_lines(
        &pmp,
        &d,
        &shooter.names,
        if singular_arc {
            "Pontryagin check of the bang-bang profile"
        } else {
            "Pontryagin check"
        },
    ));
    let w = &mut summary;
    let k = d.switches.len();
    for f in [0.99, 0.95] {
        let t = f * d.t_final;
        let starts = vec![d.switches.iter().map(|s| s * f).collect::<Vec<_>>()];
        let same = maneuver::min_miss_at(&mut shooter, t, k, &starts);
        let more = maneuver::min_miss_at(&mut shooter, t, k + 1, &[]);
        let _ = writeln!(
            w,
            "shorter: T = {f} T* = {t:.6} s: least miss {same:.3e} with {k} switches, {more:.3e} \
             with {}",
            k + 1
        );
    }
    write_switching(
        &args.out,
        "switching_function",
        &pmp,
        &d.profile(),
        shooter.max_torque,
    )?;
    if singular_arc {
        singular_section(args, &text, &mut shooter, &d, &pmp, &mut summary)?;
    }
    let w = &mut summary;

    let sm = maneuver::smooth(&mut shooter, &d, args.ramp_fraction).map_err(|e| anyhow!(e))?;
    let smooth_text = with_profile(&text, &args.model, shooter.torquer, &sm.profile)?;
    let smooth_path = args.out.join("maneuver_smooth.toml");
    std::fs::write(&smooth_path, &smooth_text)?;
    let smooth_model = Model::from_file(&smooth_path).map_err(|e| anyhow!("{e}"))?;
    let _ = writeln!(
        w,
        "smoothed: {}, peak |torque| {:.4} x the limit, zero-order miss {:.2e}",
        profile_toml(&sm.profile),
        sm.peak_over_limit,
        sm.miss
    );
    if sm.peak_over_limit > 1.0 + 1e-9 {
        let _ = writeln!(
            w,
            "  note: to keep the bang-bang's T the smoothed profile peaks at {:.4} x the torquer's \
             max_torque ({} N m), which no run checks: maneuver_smooth.toml asks more torque \
             than the limit; a smaller --ramp-fraction lowers the peak",
            sm.peak_over_limit, shooter.max_torque
        );
    }

    if !args.no_vibration {
        let t_end = d.t_final + args.after;
        let (scene, vibration_on) = vibration_scene(args.path, &model, &text);
        let vb = vibration(&bang_model, scene, t_end)?;
        let vs = vibration(&smooth_model, scene, t_end)?;
        let rows = [
            ("bang-bang", after(&vb, d.t_final), &vb),
            ("smoothed ", after(&vs, d.t_final), &vs),
        ];
        let damped =
            (model.bodies.iter()).any(|b| flexmb_runtime::integrals::Integrals::of_body(b).damped);
        let gravity = model.simulation.gravity != nalgebra::Vector3::zeros();
        let _ = writeln!(
            w,
            "residual vibration, nonlinear model ({vibration_on}, control off, DOP853 rtol 1e-9), \
             t in [T, T + {}] s (the target is rest, so the energy left, kinetic and strain, is \
             residual motion{}; {}):",
            args.after,
            if gravity {
                ", with the strain of the static sag under gravity; the drift counts gravity's \
                 potential"
            } else {
                ""
            },
            if damped {
                "the structural damping takes it out, so its drift is the damping's loss"
            } else {
                "with no input it is constant, its drift is a check of the run"
            }
        );
        for (name, (e, drift, strain, q), v) in &rows {
            let _ = writeln!(
                w,
                "  {name}: energy left {e:.4e} J (drift {drift:.1e}), largest strain energy \
                 {strain:.4e} J, largest |q| {q:.4e} m ({} steps, {:.2} s)",
                v.steps, v.wall
            );
        }
        let (b, s) = (rows[0].1, rows[1].1);
        if model.bodies.iter().all(|b| b.n_q() == 0) {
            // Rigid bodies only: nothing vibrates, the energies left are round-off.
            let _ = writeln!(w, "  smoothed / bang-bang: n/a (no elastic coordinates)");
        } else {
            let _ = writeln!(
                w,
                "  smoothed / bang-bang: energy left {:.3}, largest strain energy {:.3}, largest \
                 |q| {:.3}",
                s.0 / b.0,
                s.2 / b.2,
                s.3 / b.3
            );
        }
        write_vibration(&args.out, &vb, &vs, d.t_final)?;
    }
    std::fs::write(args.out.join("summary.txt"), &summary)?;
    print!("{summary}");
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The cell counts of the bang-singular-bang design (each twice the one before).
const SINGULAR_CELLS: [usize; 3] = [5, 10, 20];

/// The bang-singular-bang design that follows a bang-bang one whose check shows a singular arc:
/// its figures for every cell count, `maneuver_singular.toml` read back and run, shorter times,
/// its switching function, and the verdict `Pontryagin check: ...` of the finest.
fn singular_section(
    args: &DesignArgs,
    text: &str,
    shooter: &mut maneuver::Shooter,
    d: &ManeuverDesign,
    pmp: &PmpCheck,
    summary: &mut String,
) -> Result<()> {
    let start = Instant::now();
    let runs = shooter.runs;
    let designs =
        maneuver::design_singular(shooter, d, pmp, &SINGULAR_CELLS).map_err(|e| anyhow!(e))?;
    let wall = start.elapsed().as_secs_f64();
    let (wa, wb) = pmp.wrong_window.unwrap_or((0.0, 0.0));
    let _ = writeln!(
        summary,
        "bang-singular-bang (the bang-bang check shows a singular arc on [{wa:.4}, {wb:.4}] s): \
         bang arcs and a free arc of K cells, the cell torques from the closed-form singular \
         control u_sing = -lambda^T [f,[f,b]] / lambda^T [b,[f,b]], the durations descended to \
         the least T on the target ({} zero-order runs, {wall:.1} s):",
        shooter.runs - runs
    );
    let mut checks = Vec::new();
    for sd in &designs {
        let c = maneuver::pmp_check_singular(shooter, sd, 2001).map_err(|e| anyhow!(e))?;
        let a = c.arc.as_ref().ok_or_else(|| anyhow!("no arc check"))?;
        let _ =
            writeln!(
            summary,
            "  {:2} cells: T = {:.10} s, miss {:.2e}, switches {:?} s, free arc [{:.6}, {:.6}] s \
             (a sign change of S {:.1e} s from a junction); on it |S|/max|S| <= {:.2e}, |u|/M <= {:.4}, cells - u_sing <= {:.2e} M, \
             -d/du(d2S/dt2)/max|S| in [{:.3e}, {:.3e}] s^-2 (GLC: >= 0); check {}",
            sd.values.len(),
            sd.t_final,
            sd.miss,
            sd.switches().iter().map(|x| format!("{x:.6}")).collect::<Vec<_>>(),
            sd.t_a,
            sd.t_b,
            a.junction_offset,
            a.s_peak,
            a.u_peak,
            a.u_sing_gap,
            a.glc.0,
            a.glc.1,
            if c.holds(PMP_SWITCH_TOL * sd.t_final, PMP_H_TOL) {
                "PASSED"
            } else {
                "FAILED"
            }
        );
        checks.push(c);
    }
    let (sd, c) = match (designs.last(), checks.last()) {
        (Some(sd), Some(c)) => (sd, c),
        _ => bail!("no bang-singular-bang design"),
    };
    let _ =
        writeln!(
        summary,
        "designed (bang-singular-bang, {} cells): T = {:.10} s ({:.3e} s less than the bang-bang \
         profile), {} N m first, switches at {:?} s, free arc [{:.9}, {:.9}] s, cell torques {:?} \
         N m, then {} N m",
        sd.values.len(),
        sd.t_final,
        d.t_final - sd.t_final,
        sd.sign * sd.max_torque,
        sd.switches().iter().map(|x| format!("{x:.9}")).collect::<Vec<_>>(),
        sd.t_a,
        sd.t_b,
        sd.values.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>(),
        sd.after_sign * sd.max_torque
    );
    let path = args.out.join("maneuver_singular.toml");
    std::fs::write(
        &path,
        with_profile(text, &args.model, shooter.torquer, &sd.profile())?,
    )?;
    let written = Model::from_file(&path).map_err(|e| anyhow!("{e}"))?;
    let miss = shooter
        .miss(&written.torquers[shooter.torquer].profile, sd.t_final)
        .map_err(|e| anyhow!(e))?;
    let _ = writeln!(
        summary,
        "zero-order run of {}: target missed by {:.2e} at most (tolerance {MISS_TOL:.0e})",
        path.display(),
        miss.amax()
    );
    let mut pl = pmp_lines(c, d, &shooter.names, "Pontryagin check");
    // The switch lines of `pmp_lines` name the bang-bang's switches; the verdict is the line.
    pl = pl.lines().next().unwrap_or_default().to_string() + "\n";
    // `maneuver.toml` keeps the bang-bang profile, whose check failed above: say which file the
    // verdict is of, or a last line "PASSED" reads as that profile's.
    let _ = writeln!(
        summary,
        "the verdict, of the bang-singular-bang profile in {} (the bang-bang profile in \
         maneuver.toml failed its check above):",
        path.display()
    );
    summary.push_str(&pl);
    for f in [0.999, 0.99] {
        let m = maneuver::min_miss_singular(shooter, sd, f * sd.t_final);
        let _ = writeln!(
            summary,
            "shorter (bang-singular-bang): T = {f} T* = {:.6} s: least miss {m:.3e}",
            f * sd.t_final
        );
    }
    write_switching(
        &args.out,
        "switching_function_singular",
        c,
        &sd.profile(),
        sd.max_torque,
    )?;
    Ok(())
}

fn write_switching(
    dir: &Path,
    name: &str,
    p: &PmpCheck,
    prof: &Profile,
    max_torque: f64,
) -> Result<()> {
    let mut csv = String::from("t,switching_function,hamiltonian,torque\n");
    for i in 0..p.t.len() {
        let _ = writeln!(
            csv,
            "{},{:e},{:e},{}",
            p.t[i],
            p.s[i],
            p.h[i],
            prof.value(p.t[i])
        );
    }
    std::fs::write(dir.join(format!("{name}.csv")), csv)?;
    let smax = p.s.iter().map(|x| x.abs()).fold(0.0, f64::max).max(1e-300);
    let series = vec![
        Series {
            label: Some("S(t) / max |S|".into()),
            color: RGBColor(31, 119, 180),
            dashed: false,
            points: p.t.iter().zip(&p.s).map(|(t, s)| (*t, s / smax)).collect(),
        },
        Series {
            label: Some("-u(t) / M".into()),
            color: RGBColor(214, 39, 40),
            dashed: true,
            points: p
                .t
                .iter()
                .map(|&t| (t, -prof.value(t) / max_torque))
                .collect(),
        },
    ];
    line_chart(
        &dir.join(name),
        "Switching function of the designed maneuver (PMP: u = -M sign S)",
        "t (s)",
        "normalised",
        &series,
    )?;
    Ok(())
}

fn write_vibration(dir: &Path, b: &Vibration, s: &Vibration, t_f: f64) -> Result<()> {
    let mut csv = String::from(
        "t,bang_bang.energy,smoothed.energy,bang_bang.strain_energy,smoothed.strain_energy,\
         bang_bang.max_abs_q,smoothed.max_abs_q\n",
    );
    for i in 0..b.t.len().min(s.t.len()) {
        let _ = writeln!(
            csv,
            "{},{:e},{:e},{:e},{:e},{:e},{:e}",
            b.t[i], b.total[i], s.total[i], b.strain[i], s.strain[i], b.max_q[i], s.max_q[i]
        );
    }
    std::fs::write(dir.join("residual_vibration.csv"), csv)?;
    let pts = |v: &Vibration| v.t.iter().copied().zip(v.strain.iter().copied()).collect();
    let series = vec![
        Series {
            label: Some("bang-bang (minimum time)".into()),
            color: RGBColor(214, 39, 40),
            dashed: false,
            points: pts(b),
        },
        Series {
            label: Some("versine, same duration".into()),
            color: RGBColor(31, 119, 180),
            dashed: false,
            points: pts(s),
        },
        Series {
            label: Some(format!("maneuver ends, T = {t_f:.3} s")),
            color: RGBColor(120, 120, 120),
            dashed: true,
            points: vec![
                (t_f, 0.0),
                (t_f, b.strain.iter().copied().fold(0.0, f64::max)),
            ],
        },
    ];
    line_chart(
        &dir.join("residual_vibration"),
        "Strain energy, nonlinear model, control off",
        "t (s)",
        "J",
        &series,
    )?;
    Ok(())
}
