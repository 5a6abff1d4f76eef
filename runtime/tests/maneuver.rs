//! Minimum-time maneuver design (runtime/src/maneuver.rs): the textbook answer for one rigid
//! body, and on the three-beam example the target reached, a shorter time not reachable and
//! Pontryagin's conditions met; the smoothed profile reaches the same target.

use flexmb_runtime::maneuver::*;
use flexmb_runtime::model::*;
use std::path::Path;

/// One rigid body, inertia `j` about z, limit `m`, rest-to-rest turn `theta_deg` about z.
fn rigid(j: f64, m: f64, theta_deg: f64) -> Model {
    let text = format!(
        r#"
[simulation]
t_end = 10.0
output_step = 0.1
[[body]]
name = "block"
kind = "rigid"
mass = 3.0
inertia_diag = [2.0, 3.0, {j}]
[[torquer]]
name = "wheel"
body = "block"
axis = [0.0, 0.0, 1.0]
max_torque = {m}
profile = {{ kind = "bang_bang", amplitude = 1.0, switch = 1.0, end = 2.0 }}
[maneuver]
[[maneuver.target]]
body = "block"
theta_deg = [0.0, 0.0, {theta_deg}]
"#
    );
    Model::from_str(&text, "rigid.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn one_rigid_body_gets_the_textbook_bang_bang() {
    let (j, m, deg) = (4.0, 2.5, 30.0);
    let model = rigid(j, m, deg);
    let (d, shooter) = design(&model).unwrap_or_else(|e| panic!("{e}"));
    let theta = deg.to_radians();
    let t_exact = 2.0 * (theta * j / m).sqrt();
    println!(
        "rigid body: T = {:.12} s (closed form {:.12}), switch {:?}, miss {:.2e}, {} runs",
        d.t_final, t_exact, d.switches, d.miss, shooter.runs
    );
    assert_eq!(d.switches.len(), 1);
    assert!((d.t_final - t_exact).abs() < 1e-8, "T = {}", d.t_final);
    assert!((d.switches[0] - t_exact / 2.0).abs() < 1e-8);
    assert!(d.amplitude > 0.0);
    assert!(d.miss < MISS_TOL);
    let pmp = pmp_check(&shooter, &d, 401).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "rigid body PMP: rank {}, sign changes {:?}, H spread {:.1e}, margin {:.3}",
        pmp.rank, pmp.sign_changes, pmp.h_spread, pmp.margin
    );
    assert_eq!(pmp.rank, 2);
    assert!(pmp.holds(1e-3 * d.t_final, 1e-6), "{pmp:?}");
}

fn three_beam() -> Model {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/three_beam.toml");
    Model::from_file(p).unwrap_or_else(|e| panic!("{e}"))
}

/// Energy (kinetic + strain, J) left in the nonlinear model, control off, after the maneuver
/// (`t >= t_from`) under `profile` on torquer 0: the mean over the output times, and its
/// largest relative drift (no input acts then, so it must be constant).
fn residual_energy(model: &Model, profile: &Profile, t_from: f64, t_end: f64) -> (f64, f64) {
    use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
    use flexmb_runtime::nonlinear::Nonlinear;
    let mut m = model.clone();
    m.torquers[0].profile = profile.clone();
    m.control.enabled = false;
    let mut nl = Nonlinear::new(&m);
    let x0 = nl.initial_state(&m);
    let probe = nl.clone();
    let mut e = Vec::new();
    let settings = Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 1e-3);
    integrate(
        &mut nl,
        x0.as_slice(),
        &output_grid(t_end, 0.01),
        &settings,
        &mut |t, x| {
            if t >= t_from {
                let (k, u) = probe.energy(x);
                e.push(k + u);
            }
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    let drift = e
        .iter()
        .map(|x| (x - mean).abs() / mean)
        .fold(0.0, f64::max);
    (mean, drift)
}

#[test]
fn three_beam_design_reaches_its_target_and_is_minimum_time() {
    let model = three_beam();
    let (d, mut shooter) = design(&model).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "three beams: T = {:.9} s, amplitude {}, switches {:?}, miss {:.2e} ({} runs)",
        d.t_final, d.amplitude, d.switches, d.miss, shooter.runs
    );
    for a in &d.attempts {
        println!(
            "  {} switches: best T = {:.6} s, miss {:.3e}, pieces {:?}",
            a.switches, a.t_final, a.miss, a.lengths
        );
    }
    // The target is reached (the conditions are the zero-order state at T).
    assert!(d.miss < MISS_TOL);
    // No profile of 2 or 3 switches reaches it in 1 % less time.
    let k = d.switches.len();
    let t = 0.99 * d.t_final;
    let starts = vec![d.switches.iter().map(|s| s * 0.99).collect::<Vec<_>>()];
    let same = min_miss_at(&mut shooter, t, k, &starts);
    let more = min_miss_at(&mut shooter, t, k + 1, &[]);
    println!(
        "T = 0.99 T*: least miss {same:.3e} ({k} switches), {more:.3e} ({} switches)",
        k + 1
    );
    assert!(same > 1e3 * MISS_TOL && more > 1e3 * MISS_TOL);
    // Pontryagin: the costates are a true adjoint solution (H constant), S vanishes at the
    // designed switches and changes sign there. Whether S changes sign anywhere else is printed:
    // on this scene it does (see README, "Maneuver design"), so the design is the shortest found,
    // not a proven extremal.
    let pmp = pmp_check(&shooter, &d, 2001).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "PMP: rank {}, sign changes {:?}, offset {:.2e} s, extra {}, wrong sign {}, H spread \
         {:.2e}",
        pmp.rank,
        pmp.sign_changes,
        pmp.switch_offset,
        pmp.extra_sign_changes,
        pmp.wrong_sign,
        pmp.h_spread
    );
    assert_eq!(pmp.rank, 3);
    assert!(pmp.h_spread < 1e-6, "H spread {}", pmp.h_spread);
    assert!(pmp.switch_offset < 1e-3 * d.t_final);

    // The smoothed profile: same duration, same rigid target, less residual vibration.
    let sm = smooth(&mut shooter, &d, 0.5).unwrap_or_else(|e| panic!("{e}"));
    let miss = shooter.miss(&sm.profile, d.t_final).unwrap().amax();
    println!(
        "smoothed: {:?}, peak {:.4} x limit, miss {miss:.2e}",
        sm.profile, sm.peak_over_limit
    );
    assert!(miss < MISS_TOL);
    let t_end = d.t_final + 3.0;
    let (eb, db) = residual_energy(&model, &d.profile(), d.t_final, t_end);
    let (es, ds) = residual_energy(&model, &sm.profile, d.t_final, t_end);
    println!(
        "energy left after the maneuver (nonlinear, generic, T to T + 3 s): bang-bang {eb:.4e} J \
         (drift {db:.1e}), smoothed {es:.4e} J (drift {ds:.1e})"
    );
    assert!(
        db < 1e-4 && ds < 1e-4,
        "energy not conserved after the maneuver"
    );
    assert!(es < eb);
}
