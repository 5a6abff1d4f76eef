//! Long chains: 10, 20 and 50 flexible beams hinged tip to root. Their free motion
//! must conserve linear and angular momentum (zero order and nonlinear) and energy; the cost per
//! right-hand side and per step against N is measured by `benches/chains.rs`, not here.

use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::zero_order::ZeroOrder;

mod common;
use common::chain_model;

fn chain(n: usize) -> Model {
    Model::from_str(&chain_model(n), format!("chain{n}.toml")).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn long_chains_conserve_momentum_at_zero_order() {
    for n in [10, 20, 50] {
        let m = chain(n);
        let mut sys = ZeroOrder::new(&m);
        let x0 = ZeroOrder::initial_state(&m);
        let probe = ZeroOrder::new(&m);
        let c0 = probe.center_of_mass(x0.as_slice());
        let (p0, h0) = (
            probe.linear_momentum(x0.as_slice()),
            probe.angular_momentum(x0.as_slice(), &c0),
        );
        let e0 = probe.kinetic_energy(x0.as_slice());
        let (mut dp, mut dh, mut de): (f64, f64, f64) = (0.0, 0.0, 0.0);
        let st = integrate(
            &mut sys,
            x0.as_slice(),
            &output_grid(2.0, 0.1),
            &Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.0),
            &mut |_, x| {
                let c = probe.center_of_mass(x);
                dp = dp.max((probe.linear_momentum(x) - p0).norm());
                dh = dh.max((probe.angular_momentum(x, &c) - h0).norm() / h0.norm());
                de = de.max((probe.kinetic_energy(x) - e0).abs() / e0);
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("chain {n}: {e}"));
        println!(
            "chain of {n} beams, zero order, 2 s: {} steps; |dP| {dp:.2e} kg m/s (P0 {:.2e}), \
             |dH|/|H| {dh:.2e}, |dE|/E {de:.2e}",
            st.steps,
            p0.norm()
        );
        assert!(
            dp < 1e-9 * (1.0 + p0.norm()) && dh < 1e-8 && de < 1e-8,
            "{dp} {dh} {de}"
        );
    }
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn long_chains_conserve_momentum_and_energy_nonlinear() {
    // 0.2 s: the generic nonlinear path factors a dense mass matrix of 8 N free velocities per
    // right-hand side (the 20-beam chain over 0.5 s took 2.5 min here), so the 50-body chain is
    // left to the bench.
    for n in [10, 20] {
        let m = chain(n);
        let mut nl = Nonlinear::new(&m);
        let x0 = nl.initial_state(&m);
        let probe = nl.clone();
        let c0 = probe.center_of_mass(x0.as_slice());
        let (p0, h0) = probe.momenta(x0.as_slice(), &c0);
        let (t0, u0) = probe.energy(x0.as_slice());
        let (mut dp, mut dh, mut de): (f64, f64, f64) = (0.0, 0.0, 0.0);
        let st = integrate(
            &mut nl,
            x0.as_slice(),
            &output_grid(0.2, 0.05),
            &Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.0),
            &mut |_, x| {
                let c = probe.center_of_mass(x);
                let (p, h) = probe.momenta(x, &c);
                let (t, u) = probe.energy(x);
                dp = dp.max((p - p0).norm());
                dh = dh.max((h - h0).norm() / h0.norm());
                de = de.max(((t + u) - (t0 + u0)).abs() / (t0 + u0));
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("chain {n}: {e}"));
        println!(
            "chain of {n} beams, nonlinear, 0.2 s: {} steps; |dP| {dp:.2e} kg m/s (P0 {:.2e}), \
             |dH|/|H| {dh:.2e}, |dE|/E {de:.2e}",
            st.steps,
            p0.norm()
        );
        assert!(
            dp < 1e-8 * (1.0 + p0.norm()) && dh < 1e-8 && de < 1e-8,
            "{dp} {dh} {de}"
        );
    }
}
