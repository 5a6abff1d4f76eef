//! Prescribed hub rotation and the spin-up problem: the prescribed angle follows its
//! closed form; without centrifugal stiffening the run stops when the spin passes the first
//! clamped bending frequency (at the time the closed-form rate reaches it) and, with the check
//! off, the response grows without bound; with the stiffening it stays bounded, the perturbed
//! solution agrees with the nonlinear one, and the rotating cantilever's first frequency has the
//! Southwell coefficient 1.193 of the literature.

use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use std::f64::consts::PI;

fn spin_up(stiffening: bool) -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/spin_up.toml");
    let mut m = Model::from_file(path).unwrap_or_else(|e| panic!("{e}"));
    m.simulation.geometric_stiffening = stiffening;
    m
}

/// Kane-Ryan-Banerjee spin-up, written here independently of the runtime's profile.
fn krb(t: f64, w: f64, ts: f64) -> (f64, f64) {
    if t < ts {
        let th =
            w / ts * (t * t / 2.0 + (ts / (2.0 * PI)).powi(2) * ((2.0 * PI * t / ts).cos() - 1.0));
        let rate = w / ts * (t - ts / (2.0 * PI) * (2.0 * PI * t / ts).sin());
        (th, rate)
    } else {
        (w * t - w * ts / 2.0, w)
    }
}

/// First clamped bending frequency of the KRB beam, `1.8751^2 sqrt(E I / (rho A L^4))`.
fn omega_1() -> f64 {
    1.875_104_068_711_961f64.powi(2) * (7e10_f64 * 2e-7 / (3000.0 * 4e-4 * 1e4)).sqrt()
}

/// Runs `kind` on `m`; returns (times, theta.3, omega.z, in-frame tip deflection y) per output
/// time, or the error.
fn run(
    m: &Model,
    kind: SolutionKind,
    check: bool,
    t_end: f64,
) -> (Vec<[f64; 4]>, Result<(), String>) {
    let mut sol = Solution::new(m, kind, &Options::default());
    let mut nl = Nonlinear::new(m);
    nl.stiffness_check = check;
    if kind == SolutionKind::Nonlinear {
        sol.dynamics = Box::new(nl.clone());
    }
    let observer = sol.observer;
    let mut rows = Vec::new();
    let s = Settings::new(IntegratorKind::Dop853, 1e-9, 1e-11, 0.0);
    let res = integrate(
        sol.dynamics.as_mut(),
        sol.x0.as_slice(),
        &output_grid(t_end, 0.05),
        &s,
        &mut |t, x| {
            let b = &observer.snapshot(x)[0];
            let local = b.c * (b.tip - b.r);
            rows.push([t, b.theta.z, b.omega.z, local.y]);
            Ok(())
        },
    );
    (rows, res.map(|_| ()).map_err(|e| e.to_string()))
}

#[test]
fn the_prescribed_rotation_follows_its_closed_form() {
    let m = spin_up(true);
    for kind in [
        SolutionKind::Zero,
        SolutionKind::Nonlinear,
        SolutionKind::Perturbed,
    ] {
        let (rows, res) = run(&m, kind, true, 20.0);
        res.unwrap();
        let err = rows
            .iter()
            .map(|r| {
                let (th, rate) = krb(r[0], 6.0, 15.0);
                (r[1] - th).abs().max((r[2] - rate).abs())
            })
            .fold(0.0, f64::max);
        let th_max = rows.last().unwrap()[1];
        println!(
            "{kind:?}: prescribed angle and rate vs closed form over 20 s: {err:.2e} (angle \
             reaches {th_max:.1} rad; dop853 rtol 1e-9)"
        );
        assert!(err < 1e-8 * (1.0 + th_max), "{kind:?}: {err}");
    }
}

#[test]
fn without_stiffening_the_run_stops_when_the_spin_passes_the_first_frequency() {
    let m = spin_up(false);
    let w1 = omega_1();
    // t* where the closed-form rate reaches w1 (bisection on [0, T_s]).
    let (mut a, mut b) = (0.0, 15.0);
    for _ in 0..60 {
        let c = 0.5 * (a + b);
        if krb(c, 6.0, 15.0).1 < w1 {
            a = c
        } else {
            b = c
        }
    }
    for kind in [SolutionKind::Nonlinear, SolutionKind::Perturbed] {
        let (_, res) = run(&m, kind, true, 30.0);
        let e = res.expect_err("the run must stop");
        println!("{kind:?}: {e}");
        assert!(e.contains("centrifugal stiffening"), "{e}");
        assert!(e.contains("geometric_stiffening = true"), "{e}");
        assert!(e.contains("body `beam`"), "{e}");
        let t_stop: f64 = e
            .split("at t = ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|s| s.parse().ok())
            .expect("a time in the message");
        println!(
            "  stopped at t = {t_stop:.4} s; closed-form rate reaches omega_1 = {w1:.4} rad/s at \
             {a:.4} s"
        );
        assert!(t_stop >= a - 1e-6 && t_stop < a + 0.05, "{t_stop} vs {a}");
    }
}

#[test]
fn without_stiffening_the_response_grows_without_bound_and_with_it_stays_bounded() {
    let (soft, soft_res) = run(&spin_up(false), SolutionKind::Nonlinear, false, 30.0);
    let peak = |rows: &[[f64; 4]], t0: f64, t1: f64| {
        rows.iter()
            .filter(|r| r[0] >= t0 && r[0] <= t1)
            .map(|r| r[3].abs())
            .fold(0.0, f64::max)
    };
    let t_last = soft.last().unwrap()[0];
    println!(
        "no stiffening, check off: tip deflection peak {:.3e} m up to t = 8 s, {:.3e} m up to \
         t = {t_last:.2} s; run: {soft_res:?}",
        peak(&soft, 0.0, 8.0),
        peak(&soft, 0.0, 30.0)
    );
    let (stiff, res) = run(&spin_up(true), SolutionKind::Nonlinear, true, 30.0);
    res.unwrap();
    let (pert, res) = run(&spin_up(true), SolutionKind::Perturbed, true, 30.0);
    res.unwrap();
    let (p_up, p_mid, p_end) = (
        peak(&stiff, 0.0, 15.0),
        peak(&stiff, 15.0, 22.5),
        peak(&stiff, 22.5, 30.0),
    );
    let diff = stiff
        .iter()
        .zip(&pert)
        .map(|(a, b)| (a[3] - b[3]).abs())
        .fold(0.0, f64::max);
    println!(
        "stiffening: tip deflection peak {p_up:.4} m during the spin-up, {p_mid:.3e} m on \
         [15, 22.5] s, {p_end:.3e} m on [22.5, 30] s; perturbed vs nonlinear {diff:.2e} m"
    );
    // Unbounded: without stiffening (and without the check) the deflection outgrows the beam
    // (the deflection check stops the run) soon after the spin passes omega_1 (t = 8.51 s).
    let grown = peak(&soft, 0.0, 30.0);
    let stop = soft_res.err().unwrap_or_default();
    assert!(grown > 20.0 * p_up, "{grown} vs {p_up}");
    assert!(
        stop.contains("larger than the beam") && t_last < 12.0,
        "{stop}"
    );
    // ... and its message names the missing stiffening as the likely cause.
    assert!(
        stop.contains("note: body `beam` spins across its axis")
            && stop.contains("geometric_stiffening = true"),
        "{stop}"
    );
    // Bounded, and of the size of the quasi-static deflection of a cantilever under the
    // inertial load rho A alpha x of the angular acceleration, 11 w_0 L^4 / (120 E I) with
    // w_0 = rho A alpha L (a handbook formula), softened and stiffened by the spin as
    // omega_0^2 / (omega_0^2 + (k - 1) Omega^2), k = 1.193 (Southwell, in-plane bending).
    let w0 = omega_1();
    let qs = (0..1500)
        .map(|i| {
            let t = i as f64 * 0.01;
            let alpha = 6.0 / 15.0 * (1.0 - (2.0 * PI * t / 15.0).cos());
            let rate = krb(t, 6.0, 15.0).1;
            11.0 * 1.2 * alpha * 10.0 * 1e4 / (120.0 * 1.4e4) * w0 * w0
                / (w0 * w0 + 0.193 * rate * rate)
        })
        .fold(0.0, f64::max);
    println!("quasi-static estimate of the spin-up peak: {qs:.4} m");
    assert!((p_up - qs).abs() < 0.1 * qs, "{p_up} vs {qs}");
    assert!(p_end <= 1.2 * p_mid, "{p_mid} {p_end}");
    assert!(diff < 0.02 * p_up, "{diff}");
}

/// A cantilever of 6 clamped-free functions spinning at a constant `rate` about z, bending in
/// `dir`, started with a small first-function deflection.
fn rotating_cantilever(dir: &str, rate: f64, stiffening: bool) -> Model {
    let text = format!(
        r#"
[simulation]
t_end = 1.0
output_step = 0.01
geometric_stiffening = {stiffening}

[[body]]
name = "blade"
kind = "beam"
length = 10.0
area = 4e-4
iz = 2e-7
iy = 2e-7
density = 3000.0
youngs_modulus = 7e10
xi = [0.0, 1.0]
bending = ["{dir}"]
shape_functions = ["CF1", "CF2", "CF3", "CF4", "CF5", "CF6"]
initial = {{ q = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0] }}

[[prescribed]]
body = "blade"
rotation = {{ kind = "constant_rate", rate = {rate} }}
"#
    );
    Model::from_str(&text, "rotating_cantilever.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// First natural frequency from the time history of q.1: mean period between its first and
/// last upward zero crossings (interpolated) over `t_end`.
fn measured_frequency(m: &Model, t_end: f64) -> f64 {
    let mut sys = Nonlinear::new(m);
    let x0 = sys.initial_state(m);
    let q0 = sys.layout.q(0);
    let mut prev: Option<(f64, f64)> = None;
    let mut ups = Vec::new();
    integrate(
        &mut sys,
        x0.as_slice(),
        &output_grid(t_end, 0.002),
        &Settings::new(IntegratorKind::Dop853, 1e-11, 1e-13, 0.0),
        &mut |t, x| {
            let q = x[q0];
            if let Some((tp, qp)) = prev {
                if qp < 0.0 && q >= 0.0 {
                    ups.push(tp + (t - tp) * (-qp) / (q - qp));
                }
            }
            prev = Some((t, q));
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let n = ups.len() - 1;
    2.0 * PI * n as f64 / (ups[n] - ups[0])
}

#[test]
fn the_rotating_cantilever_has_the_southwell_coefficient() {
    // Southwell: omega^2 = omega_0^2 + k Omega^2 out of the plane of rotation (bending z under a
    // spin about z), omega_0^2 + (k - 1) Omega^2 in it (the centrifugal softening -Omega^2 M),
    // k = 1.1932 for the first mode of a uniform cantilever on a hub of radius 0 (Wright, Smith,
    // Thresher & Wang 1982, J. Appl. Mech. 49; Hodges & Rutkowski 1981).
    // k itself falls slowly with the spin: the tabulated exact first frequencies
    // omega / sqrt(EI / (rho A L^4)) are 3.5160 at rest, 3.6816 at nondimensional spin
    // nu = Omega / sqrt(EI / (rho A L^4)) = 1 and 4.7973 at nu = 3 (Wright et al. 1982, Table 1),
    // k = 1.192 and 1.1835; in the plane, omega^2 = omega_flap^2 - Omega^2.
    let w0 = omega_1();
    let unit = (1.4e4_f64 / 1.2e4).sqrt();
    for (dir, nu, flap) in [
        ("z", 1.0, 3.6816),
        ("z", 3.0, 4.7973),
        ("y", 1.0, 3.6816),
        ("y", 3.0, 4.7973),
    ] {
        let rate = nu * unit;
        let expect = if dir == "z" {
            flap * unit
        } else {
            ((flap * unit).powi(2) - rate * rate).sqrt()
        };
        let w = measured_frequency(&rotating_cantilever(dir, rate, true), 25.0);
        let k = (w * w - w0 * w0) / (rate * rate);
        println!(
            "bending {dir}, spin {rate:.4} rad/s (nu = {nu}), stiffening: first frequency \
             {w:.5} rad/s, tabulated {expect:.5} (at rest {w0:.5}); (omega^2 - omega_0^2) / \
             Omega^2 = {k:.4}"
        );
        assert!(
            (w - expect).abs() < 2e-4 * expect,
            "{dir} {nu}: {w} vs {expect}"
        );
        if dir == "y" && nu == 1.0 {
            // Without stiffening only the softening is left: omega^2 = omega_0^2 - Omega^2.
            let w = measured_frequency(&rotating_cantilever(dir, rate, false), 25.0);
            let k = (w * w - w0 * w0) / (rate * rate);
            println!("bending y, no stiffening: (omega^2 - omega_0^2) / Omega^2 = {k:.4} (-1)");
            assert!((k + 1.0).abs() < 3e-3, "{k}");
        }
    }
}

#[test]
fn a_free_link_on_a_prescribed_hub_moves_alike_in_the_zero_order_and_nonlinear_solutions() {
    // Two independent implementations of the held, driven root velocity: the zero-order
    // block-sparse projection and the nonlinear model's dense one (a rigid scene, where the two
    // solve the same equations). The link hangs on a free hinge off the hub's axis.
    let text = r#"
[simulation]
t_end = 8.0
output_step = 0.05

[[body]]
name = "hub"
kind = "rigid"
mass = 50.0
inertia_diag = [5.0, 5.0, 5.0]

[[body]]
name = "link"
kind = "rigid"
parent = "hub"
hinge = [1.0, 0.0, 0.0]
mass = 2.0
center_of_mass = [0.5, 0.0, 0.0]
inertia_diag = [0.01, 0.2, 0.2]
initial = { theta = [0.0, 0.0, 0.3] }

[[prescribed]]
body = "hub"
rotation = { kind = "spin_up", rate = 2.0, duration = 5.0 }
"#;
    let m = Model::from_str(text, "hub_link.toml").unwrap_or_else(|e| panic!("{e}"));
    let mut ends = Vec::new();
    for kind in [SolutionKind::Zero, SolutionKind::Nonlinear] {
        let mut sol = Solution::new(&m, kind, &Options::default());
        let observer = sol.observer;
        let mut rows = Vec::new();
        integrate(
            sol.dynamics.as_mut(),
            sol.x0.as_slice(),
            &output_grid(8.0, 0.05),
            &Settings::new(IntegratorKind::Dop853, 1e-11, 1e-13, 0.0),
            &mut |_, x| {
                let b = observer.snapshot(x);
                rows.push([b[0].theta.z, b[1].theta.z, b[1].omega.z, b[0].r.norm()]);
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        ends.push(rows);
    }
    let diff = ends[0]
        .iter()
        .zip(&ends[1])
        .map(|(a, b)| (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    let swing = ends[1]
        .iter()
        .map(|r| (r[1] - r[0]).abs())
        .fold(0.0, f64::max);
    let hub_moved = ends.iter().flatten().map(|r| r[3]).fold(0.0, f64::max);
    println!(
        "hub + free link, prescribed spin-up: zero order vs nonlinear, largest angle/rate \
         difference {diff:.2e} (the link swings up to {swing:.3} rad relative to the hub); hub \
         origin moves {hub_moved:.1e} m"
    );
    assert!(diff < 1e-8, "{diff}");
    assert!(swing > 0.1, "{swing}");
    assert!(hub_moved < 1e-12, "{hub_moved}");
}

/// A fixed root with a prescribed rotation (the rotating cantilever with `fixed = true`) spins at
/// the prescribed rate in every solution: `theta.3 = rate t`, `omega.z = rate` at every output
/// time. (The zero order holds a fixed root's velocities at rest but the prescribed rate, as the
/// nonlinear solution does.)
#[test]
fn a_fixed_root_with_a_prescribed_rotation_spins_at_its_rate_in_every_solution() {
    let rate = 3.0;
    let mut m = rotating_cantilever("y", rate, true);
    m.bodies[0].fixed = true;
    for kind in [
        SolutionKind::Zero,
        SolutionKind::Perturbed,
        SolutionKind::Nonlinear,
    ] {
        let (rows, res) = run(&m, kind, true, 1.0);
        res.unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        assert_eq!(rows.len(), 21, "{kind:?}");
        for [t, theta, omega, _] in &rows {
            assert!(
                (theta - rate * t).abs() <= 1e-9 && (omega - rate).abs() <= 1e-9,
                "{kind:?} at t = {t}: theta.3 {theta}, omega.z {omega}"
            );
        }
    }
}
