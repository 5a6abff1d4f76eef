//! The fused rates' AVX2 twins. On a CPU with AVX2 the generated scenes call
//! `<function>_rate_avx2`, the same fused rate compiled with `#[target_feature(enable = "avx2")]`.
//! Rust never contracts `a * b + c` into an FMA, so a twin must give its baseline's results bit
//! for bit: every shipped scene and solution, control on and off, is built once with the twins
//! and once with `FLEXMB_NO_AVX2` set (the baseline SSE2 code), and both right-hand sides are
//! compared at the same pseudo-random states. Each model runs twice: with its own numbers (the
//! scene then calls the own twin `<function>_rate_own`, the twin with the model's numbers folded
//! into its code) and as a copy with other numbers (the twin proper, which reads them). A test
//! binary of its own: its first test sets an environment variable, which no other thread may read
//! meanwhile (the other test reads none).

use flexmb::generated::{NONLINEAR, PERTURBED, ZERO};
use flexmb_runtime::generated::cpu_has_avx2;
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution};

mod common;
use common::{model_of, with_other_sections};

#[test]
fn avx2_twins_give_the_baseline_rates_bit_for_bit() {
    // The twins exist where the rates are fused: the three-beam scene's three, not hub_arm_3d's
    // first-order systems (over FUSE_LIMIT).
    use flexmb::generated::{hub_arm_3d, three_beam};
    let on_x86_64 = cfg!(target_arch = "x86_64");
    assert_eq!(three_beam::ZERO.rate_avx2.is_some(), on_x86_64);
    assert_eq!(three_beam::NONLINEAR.rate_avx2.is_some(), on_x86_64);
    assert_eq!(three_beam::FIRST_ORDER_PAPER.rate_avx2.is_some(), on_x86_64);
    assert_eq!(hub_arm_3d::NONLINEAR.rate_avx2.is_some(), on_x86_64);
    assert_eq!(three_beam::NONLINEAR.rate_own.is_some(), on_x86_64);
    assert_eq!(
        three_beam::FIRST_ORDER_FREE_JOINT.rate_own.is_some(),
        on_x86_64
    );
    assert!(hub_arm_3d::FIRST_ORDER_PAPER.rate.is_none());
    assert!(hub_arm_3d::FIRST_ORDER_PAPER.rate_avx2.is_none());
    if !cpu_has_avx2() {
        println!("SKIPPED: this CPU has no AVX2 (or FLEXMB_NO_AVX2 is set): no twin runs");
        return;
    }
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut compared = 0;
    for registry in [ZERO, NONLINEAR, PERTURBED] {
        for f in registry.iter() {
            let own = model_of(*f);
            let copy = with_other_sections(f.model_text(), 5);
            // Beside the shipped file, where a modal body's data file is.
            let beside = std::path::Path::new(f.source()).with_file_name("copy.toml");
            let copy = Model::from_str(&copy, beside).unwrap();
            for (numbers, model) in [("own", own), ("other", copy)] {
                // Without actuators the control setting changes nothing. An LQR law (designed anew
                // at each build of the scene, seconds) runs in Rust outside the twins, on the
                // three-beam module's rates, which three_beam itself covers with control on.
                let controls: &[bool] = if model.actuators.is_empty() || model.lqr.is_some() {
                    &[false]
                } else {
                    &[true, false]
                };
                for &control in controls {
                    let opts = Options {
                        control: Some(control),
                        first_order: f.form(),
                        ..Options::default()
                    };
                    let mut twin = f.dynamics(&model, &opts).unwrap();
                    std::env::set_var("FLEXMB_NO_AVX2", "1");
                    let base = f.dynamics(&model, &opts);
                    std::env::remove_var("FLEXMB_NO_AVX2");
                    let mut base = base.unwrap();
                    assert!(cpu_has_avx2(), "FLEXMB_NO_AVX2 was not removed");
                    let x0 = Solution::new(&model, f.solution(), &opts).x0;
                    assert_eq!(x0.len(), twin.dim(), "{} {:?}", f.name(), f.solution());
                    for k in 0..8 {
                        // Off the initial state by a few percent (and by 0.01 where it is zero).
                        let x: Vec<f64> = x0
                            .iter()
                            .map(|v| v + 0.03 * rnd() * (0.3 + v.abs()))
                            .collect();
                        let t = 0.37 * k as f64;
                        let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                        let (r1, r2) = (twin.rhs(t, &x, &mut d1), base.rhs(t, &x, &mut d2));
                        assert_eq!(
                            r1.is_ok(),
                            r2.is_ok(),
                            "{} {:?}: {r1:?} vs {r2:?}",
                            f.name(),
                            f.solution()
                        );
                        for (i, (a, b)) in d1.iter().zip(&d2).enumerate() {
                            assert!(
                                a.to_bits() == b.to_bits(),
                                "{} {:?} ({numbers} numbers) control {control}, t = {t}: \
                             component {i} ({}): AVX2 twin {a:e}, baseline {b:e}",
                                f.name(),
                                f.solution(),
                                twin.state_name(i)
                            );
                        }
                        compared += 1;
                    }
                }
            }
        }
    }
    println!("{compared} right-hand sides compared bit for bit, twin against baseline");
    assert!(compared > 400, "{compared}");
}

/// The own twins run for the shipped models: a scene calls `rate_own` where the run's `params`
/// are the module's `*_PARAMS` bit for bit, so those constants must be what the generated
/// `prepare` computes from the model's numbers at run time, in every module.
#[test]
fn the_modules_own_numbers_are_what_their_prepare_computes() {
    use flexmb::generated::*;
    use flexmb_runtime::generated::numbers;
    let mut checked = 0;
    macro_rules! check {
        ($($m:ident),*) => {$(
            let model = Model::from_str($m::MODEL_TEXT, $m::SOURCE).unwrap();
            for (what, numbers, spec_params, prepare) in [
                ("zero order", numbers::zero_order(&model), $m::ZERO.params, $m::ZERO.prepare),
                ("nonlinear", numbers::nonlinear(&model), $m::NONLINEAR.params, $m::NONLINEAR.prepare),
            ] {
                let Some(prepare) = prepare else { continue };
                let mut params = vec![0.0; spec_params.len()];
                prepare(&numbers, &mut params);
                for (i, (a, b)) in params.iter().zip(spec_params).enumerate() {
                    assert!(
                        a.to_bits() == b.to_bits(),
                        "{} {what}: params[{i}] = {a:e} at run time, {b:e} in the module",
                        $m::SOURCE
                    );
                }
                checked += 1;
            }
            assert_eq!($m::NONLINEAR.rate.is_some(), $m::NONLINEAR.rate_own.is_some() || !cfg!(target_arch = "x86_64"));
        )*};
    }
    check!(
        three_beam,
        three_beam_lqr,
        three_beam_observer,
        high_gain,
        hub_arm_3d,
        spin_up,
        spin_up_linear,
        stiff_appendage,
        stiff_beam
    );
    assert!(checked >= 16, "{checked}");
}
