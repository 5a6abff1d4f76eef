//! Minimum-time maneuver design (runtime/src/maneuver/): the textbook answer for one rigid
//! body, and on the three-beam example the target reached, a shorter time not reachable, the
//! bang-bang family failing Pontryagin's sign condition on a singular arc and the
//! bang-singular-bang design meeting it; the smoothed profile reaches the same target.
//!
//! The three-beam design shoots on the model's generated zero-order scene (as `flexmb design`
//! does; `Shooter::with_run`), about 17 times faster per right-hand side than the generic one:
//! the test checks that both shooting maps give the same end state at the designed profiles,
//! and CasADi's independent equations check the design itself.

use flexmb_runtime::maneuver::*;
use flexmb_runtime::model::*;
use std::path::Path;

/// One rigid body, inertia `j` about z, limit `m`, rest-to-rest turn `theta_deg` about z.
fn rigid(j: f64, m: f64, theta_deg: f64) -> Model {
    rigid_with(j, m, "", &format!("theta_deg = [0.0, 0.0, {theta_deg}]"))
}

/// One rigid body, inertia `j` about z, limit `m`, with `maneuver` lines in `[maneuver]` and
/// `target` lines in its `[[maneuver.target]]` after `body`.
fn rigid_with(j: f64, m: f64, maneuver: &str, target: &str) -> Model {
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
{maneuver}
[[maneuver.target]]
body = "block"
{target}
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

/// With the end rates free, full torque all the way is the fastest: to an angle in
/// `sqrt(2 theta J / M)`, to a rate in `J omega / M`, and no switch (the search started at one
/// switch, ended with two switches 5e-9 s apart that failed its own check, or panicked).
#[test]
fn a_free_end_target_gets_one_pulse_without_switches() {
    let (j, m) = (4.0, 1.7);
    let theta = 75f64.to_radians();
    for (target, t_exact) in [
        ("theta_deg = [0.0, 0.0, 75.0]", (2.0 * theta * j / m).sqrt()),
        ("omega = [0.0, 0.0, 0.5]", j * 0.5 / m),
        // Over 10 s: the first guess of T was 1 s for a rate target, and its pieces were capped
        // at 10 times it (two switches 1 ns apart came out).
        ("omega = [0.0, 0.0, 5.0]", j * 5.0 / m),
    ] {
        let model = rigid_with(j, m, "at_rest = false", target);
        let (d, shooter) = design(&model).unwrap_or_else(|e| panic!("{e}"));
        println!(
            "{target}: T = {:.12} s (closed form {t_exact:.12}), switches {:?}",
            d.t_final, d.switches
        );
        assert!(d.switches.is_empty(), "{:?}", d.switches);
        assert!((d.t_final - t_exact).abs() < 1e-8, "T = {}", d.t_final);
        assert!(d.amplitude > 0.0 && d.miss < MISS_TOL);
        let pmp = pmp_check(&shooter, &d, 401).unwrap_or_else(|e| panic!("{e}"));
        assert!(pmp.holds(1e-3 * d.t_final, 1e-6), "{pmp:?}");
        let mut shooter = shooter;
        // A shorter maneuver misses, with or without a switch.
        for k in [0, 1] {
            let miss = min_miss_at(&mut shooter, 0.99 * d.t_final, k, &[]);
            assert!(miss > 1e-3, "{k} switches at 0.99 T: {miss}");
        }
    }
}

/// A target the body starts at is refused with the file named, not "designed" as a microsecond.
#[test]
fn a_target_at_the_initial_state_is_refused() {
    let e = design(&rigid(4.0, 2.5, 0.0))
        .err()
        .expect("a design of nothing");
    println!("{e}");
    assert!(
        e.contains("rigid.toml") && e.contains("nothing to maneuver") && e.contains("theta_deg"),
        "{e}"
    );
}

/// The independent check: `scripts/min_time.py` (the planar three-body equations written from
/// scratch in CasADi, IPOPT on the switch times with CVODES arcs) from flexmb's switch times
/// rounded to 0.01 s. Skipped, with the reason, without a Python that imports casadi (the
/// build installs the pinned one into `target/flexmb-python`).
fn casadi_agrees(d: &ManeuverDesign) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf();
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let program = std::env::var("FLEXMB_PYTHON").unwrap_or_else(|_| "python3".into());
    let round = |x: f64| format!("{:.2}", x);
    let out = std::process::Command::new(&program)
        .env("PYTHONPATH", target.join("flexmb-python"))
        .arg(root.join("scripts/min_time.py"))
        .arg(root.join("models/three_beam.toml"))
        .args([
            "--switches",
            &d.switches
                .iter()
                .map(|&x| round(x))
                .collect::<Vec<_>>()
                .join(","),
        ])
        .args([
            "--t",
            &round(d.t_final),
            "--sign",
            &round(d.amplitude.signum()),
        ])
        .output();
    let out = match out {
        Ok(o) if o.status.success() => o,
        Ok(o) if String::from_utf8_lossy(&o.stderr).contains("No module named 'casadi'") => {
            println!("SKIPPED the CasADi cross-check: `{program}` cannot import casadi");
            return;
        }
        Ok(o) => panic!(
            "scripts/min_time.py failed:\n{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => {
            println!("SKIPPED the CasADi cross-check: cannot run `{program}`: {e}");
            return;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let nums: Vec<f64> = text
        .lines()
        .find_map(|l| l.strip_prefix("BANG_BANG "))
        .unwrap_or_else(|| panic!("no BANG_BANG line in:\n{text}"))
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let (t, sw) = (nums[0], nums[1..].to_vec());
    let dsw = sw
        .iter()
        .zip(&d.switches)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "CasADi/IPOPT (independent planar equations): T = {t:.9} s (flexmb {:.9}, differ \
         {:.1e} s), switches {sw:?}, largest switch difference {dsw:.1e} s",
        d.t_final,
        (t - d.t_final).abs()
    );
    assert_eq!(sw.len(), d.switches.len());
    assert!(
        (t - d.t_final).abs() < 1e-7 * d.t_final,
        "T: {t} vs {}",
        d.t_final
    );
    assert!(dsw < 1e-4, "switch times differ by {dsw} s");
}

fn three_beam() -> Model {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/three_beam.toml");
    Model::from_file(p).unwrap_or_else(|e| panic!("{e}"))
}

/// The shooting map of the three-beam model on its generated zero-order scene.
fn generated_shooter(model: &Model) -> Shooter {
    let text = std::fs::read_to_string(&model.source).unwrap();
    let run = flexmb::generated::zero_order_for(model, &text).unwrap_or_else(|e| panic!("{e}"));
    Shooter::new(model)
        .and_then(|s| s.with_run(run))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The largest difference of the end states of the generic and the given shooting maps under
/// `profile` over `t_final`, relative to the largest entry.
fn shooting_paths_differ(model: &Model, shooter: &mut Shooter, profile: &Profile, t: f64) -> f64 {
    let mut generic = Shooter::new(model).unwrap_or_else(|e| panic!("{e}"));
    let a = generic.end_state(profile, t).unwrap();
    let b = shooter.end_state(profile, t).unwrap();
    (a - &b).amax() / b.amax()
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
    // Integrated on the generated nonlinear scene (its torque profile stays in Rust, so the
    // scene of models/three_beam.toml runs any profile), the energy from the generic model.
    let probe = Nonlinear::new(&m);
    let x0 = probe.initial_state(&m);
    let mut nl = flexmb::generated::find(&m.name)
        .expect("models/three_beam.toml is generated")
        .dynamics(&m, &Default::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut e = Vec::new();
    let settings = Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 1e-3);
    integrate(
        nl.as_mut(),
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

/// The end-condition multipliers' combination of the miss, `nu . (x(T) - target)`.
fn combined(nu: &[f64], miss: &nalgebra::DVector<f64>) -> f64 {
    nu.iter().zip(miss.iter()).map(|(a, b)| a * b).sum()
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn three_beam_design_reaches_its_target_and_is_minimum_time() {
    let model = three_beam();
    let (d, mut shooter) =
        design_with(&model, generated_shooter(&model)).unwrap_or_else(|e| panic!("{e}"));
    // The generated and the generic zero-order systems are the same shooting map (DOP853 at
    // rtol 1e-12 over 9 s on each: the rhs agree to 1e-12, tests/generated.rs).
    let paths = shooting_paths_differ(&model, &mut shooter, &d.profile(), d.t_final);
    println!("generated vs generic shooting at the design: end states differ by {paths:.1e}");
    assert!(paths < 1e-9, "{paths}");
    println!(
        "three beams: T = {:.9} s, amplitude {}, switches {:?}, miss {:.2e} ({} runs)",
        d.t_final, d.amplitude, d.switches, d.miss, shooter.runs
    );
    for a in &d.attempts {
        println!(
            "  {} switches: best T = {:.9} s, miss {:.3e}, pieces {:?}",
            a.switches, a.t_final, a.miss, a.lengths
        );
    }
    // The target is reached (the conditions are the zero-order state at T).
    assert!(d.miss < MISS_TOL);
    // The 2-switch profile (the shortest with the fewest switches) is not the answer: a short
    // pulse where its switching function has the wrong sign shortens it, and the design found
    // a faster profile with more switches.
    let two = d
        .attempts
        .iter()
        .find(|a| a.switches == 2 && a.miss < MISS_TOL)
        .expect("a 2-switch profile reaches the target");
    assert!(d.switches.len() > 2 && d.t_final < two.t_final - 1e-3);
    // No profile with as many switches, or two more, reaches it in 1 % less time.
    let k = d.switches.len();
    let t = 0.99 * d.t_final;
    let starts = vec![d.switches.iter().map(|s| s * 0.99).collect::<Vec<_>>()];
    let same = min_miss_at(&mut shooter, t, k, &starts);
    println!("T = 0.99 T*: least miss {same:.3e} ({k} switches)");
    assert!(same > 1e3 * MISS_TOL);

    // Pontryagin. The costates are checked against finite differences of the shooting map: a
    // pulse of the other sign, width eps at tau, changes the combined end condition
    // nu . g by -2 u(tau) eps S(tau) to first order (S = lambda^T b with lambda(T) = nu . grad g).
    let pmp = pmp_check(&shooter, &d, 2001).unwrap_or_else(|e| panic!("{e}"));
    let profile = d.profile();
    let base = shooter.miss(&profile, d.t_final).unwrap();
    let smax = pmp.s.iter().map(|x| x.abs()).fold(0.0, f64::max);
    // The pulse is the sign pattern of `profile` with two more switches at tau -+ eps/2; the
    // effect is first order in eps with a large second-order term (the weak end condition has
    // a large multiplier), so the difference is extrapolated (Richardson, eps and 2 eps).
    let pulse_effect = |shooter: &mut Shooter, tau: f64, eps: f64| {
        let mut sw: Vec<f64> = d.switches.clone();
        sw.extend([tau - 0.5 * eps, tau + 0.5 * eps]);
        sw.sort_by(f64::total_cmp);
        let pulsed = Profile::Switched {
            amplitude: d.amplitude,
            switches: sw,
            end: d.t_final,
        };
        combined(
            &pmp.nu,
            &(shooter.miss(&pulsed, d.t_final).unwrap() - &base),
        ) / eps
    };
    for &tau in &[0.7, 3.0, 6.0, 8.0] {
        let eps = 1e-5;
        let u = profile.value(tau);
        let g = pmp
            .t
            .iter()
            .position(|&t| t >= tau)
            .expect("tau inside the grid");
        // S on the grid, linearly interpolated.
        let (ta, tb) = (pmp.t[g - 1], pmp.t[g]);
        let s = pmp.s[g - 1] + (pmp.s[g] - pmp.s[g - 1]) * (tau - ta) / (tb - ta);
        let fd =
            2.0 * pulse_effect(&mut shooter, tau, eps) - pulse_effect(&mut shooter, tau, 2.0 * eps);
        let predicted = -2.0 * u * s;
        println!(
            "pulse at {tau} s: d(nu . g)/d eps = {fd:+.8e}, -2 u S = {predicted:+.8e} (S/max|S| \
             {:+.3e})",
            s / smax
        );
        assert!(
            (fd - predicted).abs() < 1e-4 * predicted.abs().max(2.0 * u.abs() * smax * 1e-2),
            "costate against finite difference at {tau}: {fd} vs {predicted}"
        );
    }
    println!(
        "PMP: rank {}, sign changes {:?}, offset {:.2e} s, extra {}, wrong sign {} in {:?} \
         (|S| there at most {:.2e} of its peak), H spread {:.2e}, nu {:?}",
        pmp.rank,
        pmp.sign_changes,
        pmp.switch_offset,
        pmp.extra_sign_changes,
        pmp.wrong_sign,
        pmp.wrong_window,
        pmp.wrong_peak,
        pmp.h_spread,
        pmp.nu
    );
    assert_eq!(pmp.rank, 3);
    // The Hamiltonian is constant (a true adjoint solution), S vanishes and changes sign at
    // every designed switch (the first-order conditions of the switch times, 1 = J^T nu).
    assert!(pmp.h_spread < 1e-5, "H spread {}", pmp.h_spread);
    assert!(pmp.switch_offset < 1e-3 * d.t_final);
    // Transversality: lambda(T) = nu . grad g; the outer beams' angles have no target, so their
    // costates vanish at T and the two outer beams' rate multipliers are equal (the scene and
    // its motion are symmetric under the half turn that swaps them).
    let names = &shooter.names;
    let nu_of = |n: &str| pmp.nu[names.iter().position(|x| x == n).unwrap()];
    let (w2, w3) = (nu_of("beam2.omega.z"), nu_of("beam3.omega.z"));
    assert!((w2 - w3).abs() < 1e-6 * w2.abs(), "nu: {w2} vs {w3}");
    // The sign condition u = -M sign S does NOT hold, and the test says where: only inside
    // one window after the second switch, where S hovers within 1 % of its peak about zero and
    // every later switch falls. That is the signature of a singular arc (S = 0 on an interval:
    // the torque there is not at the limit, see README "Maneuver design"), which no bang-bang
    // profile satisfies; the pulses it would need shorten T less and less (the 2, 4 and 6
    // switch optima in README).
    assert!(!pmp.holds(1e-3 * d.t_final, 1e-5));
    let (wa, wb) = pmp.wrong_window.expect("wrong-sign window");
    assert!(pmp.wrong_peak < 1e-2, "|S| where wrong {}", pmp.wrong_peak);
    assert!(wa > d.switches[1] && d.switches[2..].iter().all(|&s| s > wa && s < wb));

    casadi_agrees(&d);

    // The bang-singular-bang design from that window: bang arcs, a free arc of 5, 10, 20 cells.
    let sing =
        design_singular(&mut shooter, &d, &pmp, &[5, 10, 20]).unwrap_or_else(|e| panic!("{e}"));
    let mut s_peaks = Vec::new();
    for sd in &sing {
        let c = pmp_check_singular(&shooter, sd, 2001).unwrap_or_else(|e| panic!("{e}"));
        let a = c.arc.as_ref().expect("arc check");
        println!(
            "bang-singular-bang, {} cells: T = {:.10} s, miss {:.2e}, switches {:?}, free arc \
             [{:.6}, {:.6}] s, cells {:?} N m",
            sd.values.len(),
            sd.t_final,
            sd.miss,
            sd.switches(),
            sd.t_a,
            sd.t_b,
            sd.values
                .iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect::<Vec<_>>()
        );
        println!(
            "  PMP: holds {}, sign changes {:?} (offset {:.2e} s, extra {}), wrong sign {} {:?}, \
             H spread {:.2e}; junction offset {:.2e} s; on the arc |S|/max|S| <= {:.2e}, |u|/M <= {:.4}, cells - u_sing \
             <= {:.2e} M, GLC -d/du(d2S/dt2)/max|S| in [{:.3e}, {:.3e}] s^-2",
            c.holds(1e-3 * sd.t_final, 1e-5),
            c.sign_changes,
            c.switch_offset,
            c.extra_sign_changes,
            c.wrong_sign,
            c.wrong_window,
            c.h_spread,
            a.junction_offset,
            a.s_peak,
            a.u_peak,
            a.u_sing_gap,
            a.glc.0,
            a.glc.1
        );
        assert!(sd.miss < MISS_TOL, "miss {}", sd.miss);
        assert!(sd.t_final < d.t_final);
        // The torque is off the limit on the whole arc, and the arc is a minimum (GLC).
        assert!(a.u_peak < 0.9 && a.glc.0 > 0.0);
        s_peaks.push(a.s_peak);
        if sd.values.len() >= 10 {
            assert!(c.holds(1e-3 * sd.t_final, 1e-5), "{c:?}");
        }
    }
    let best = sing.last().expect("a singular design");
    let paths = shooting_paths_differ(&model, &mut shooter, &best.profile(), best.t_final);
    println!("generated vs generic shooting at the singular design: {paths:.1e}");
    assert!(paths < 1e-9, "{paths}");
    // Faster than the 4-switch bang-bang optimum designed above. (It is also below the
    // 6-switch one, T = 9.133314352 s in README "Maneuver design"; that design is not rerun
    // here, so it is not asserted.)
    assert!(best.t_final < d.t_final - 3e-4);
    // |S| on the arc: with the cells at the closed-form singular control it is near the noise
    // of the costates' finite differences at every K (measured 1.3e-5, 1.2e-5, 4.9e-6 for 5,
    // 10, 20 cells), far below the 2.9e-3 where the 4-switch bang-bang's S hovers.
    assert!(s_peaks.iter().all(|&x| x < 1e-4), "{s_peaks:?}");
    assert!(s_peaks[2] < s_peaks[0], "{s_peaks:?}");
    // T falls as the cells are refined.
    assert!(sing
        .windows(2)
        .all(|w| w[1].t_final <= w[0].t_final + 1e-10));
    // A slightly shorter T cannot reach the target with this structure.
    for f in [0.999, 0.99] {
        let m = min_miss_singular(&mut shooter, best, f * best.t_final);
        println!("bang-singular-bang at T = {f} T*: least miss {m:.3e}");
        assert!(m > 1e2 * MISS_TOL);
    }
    // The model file form: a `table` profile with `hold` in place of the torquer's, read back
    // and run by the zero-order solution.
    let Profile::Table { t, value, .. } = best.profile() else {
        panic!("not a table")
    };
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let text = std::fs::read_to_string(&model.source).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("profile = "))
        .expect("the torquer's profile line");
    let text = text.replace(
        line,
        &format!(
            "profile = {{ kind = \"table\", t = [{}], value = [{}], interpolation = \"hold\" }}",
            list(&t),
            list(&value)
        ),
    );
    let written =
        Model::from_str(&text, "maneuver_singular.toml").unwrap_or_else(|e| panic!("{e}"));
    let miss = shooter
        .miss(&written.torquers[0].profile, best.t_final)
        .unwrap()
        .amax();
    println!("zero-order run of the model file with the singular design: miss {miss:.2e}");
    assert!(miss < MISS_TOL);
    // NOTE: no CasADi check of the singular design yet: `scripts/min_time.py --singular` (IPOPT,
    // limited-memory Hessian) started from this design, or from it rounded, leaves it for the
    // 2-switch (T = 9.1494 s) or 3-switch bang-bang local minimum; the flat free arc defeats it.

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
        "energy left after the maneuver (nonlinear, generated, T to T + 3 s): bang-bang {eb:.4e} J \
         (drift {db:.1e}), smoothed {es:.4e} J (drift {ds:.1e})"
    );
    assert!(
        db < 1e-4 && ds < 1e-4,
        "energy not conserved after the maneuver"
    );
    assert!(es < eb);
}
