//! The fixed-step integrators of flexmb-core against problems with known solutions: the order
//! of RK4 and SDIRK2 on a harmonic oscillator (exact `cos`), and SDIRK2's stability on a stiff
//! linear problem where RK4 at the same step blows up.

use flexmb_core::fixed_step::{rk4_step, Sdirk2, StepError};

const W: f64 = 3.0;

/// `x'' = -W^2 x`, `x(0) = 1`, `x'(0) = 0`: `x = cos(W t)`.
fn oscillator(_t: f64, x: &[f64; 2], dx: &mut [f64; 2]) -> Result<(), ()> {
    dx[0] = x[1];
    dx[1] = -W * W * x[0];
    Ok(())
}

/// Max-norm error at t = 2 after `n` equal steps.
fn error(n: usize, implicit: bool) -> f64 {
    let (t_end, mut x) = (2.0, [1.0, 0.0]);
    let h = t_end / n as f64;
    let sdirk = Sdirk2::default();
    for k in 0..n {
        let t = k as f64 * h;
        if implicit {
            sdirk.step(&mut oscillator, t, &mut x, h).unwrap();
        } else {
            rk4_step(&mut oscillator, t, &mut x, h).unwrap();
        }
    }
    let exact = [(W * t_end).cos(), -W * (W * t_end).sin()];
    (x[0] - exact[0]).abs().max((x[1] - exact[1]).abs())
}

#[test]
fn sdirk2_converges_at_order_two_and_rk4_at_order_four() {
    for (implicit, order, n) in [(true, 2.0, 400), (false, 4.0, 100)] {
        let (e1, e2) = (error(n, implicit), error(2 * n, implicit));
        let observed = (e1 / e2).log2();
        println!("implicit {implicit}: errors {e1:.3e}, {e2:.3e}, observed order {observed:.3}");
        assert!((observed - order).abs() < 0.1, "observed order {observed}");
    }
}

/// `y' = -1e3 (y - cos t) - sin t`, `y(0) = 1`: `y = cos t`, eigenvalue -1000.
fn stiff(t: f64, y: &[f64; 1], dy: &mut [f64; 1]) -> Result<(), ()> {
    dy[0] = -1e3 * (y[0] - t.cos()) - t.sin();
    Ok(())
}

#[test]
fn sdirk2_is_stable_on_a_stiff_problem_where_rk4_blows_up() {
    // h lambda = -10, far outside RK4's stability interval (-2.79, 0).
    let (h, n) = (0.01, 300);
    let (mut y_rk4, mut y_sdirk, mut worst) = ([1.0], [1.0], 0.0f64);
    let sdirk = Sdirk2::default();
    for k in 0..n {
        let t = k as f64 * h;
        rk4_step(&mut stiff, t, &mut y_rk4, h).unwrap();
        sdirk.step(&mut stiff, t, &mut y_sdirk, h).unwrap();
        worst = worst.max((y_sdirk[0] - (t + h).cos()).abs());
    }
    println!(
        "after {n} steps of {h}: RK4 {:.3e}, SDIRK2 largest error {worst:.3e}",
        y_rk4[0]
    );
    assert!(
        !y_rk4[0].is_finite() || y_rk4[0].abs() > 1e6,
        "RK4 stayed bounded: {}",
        y_rk4[0]
    );
    assert!(worst < 1e-5, "SDIRK2 error {worst}");
}

#[test]
fn the_rhs_error_comes_back() {
    let mut fail = |_t: f64, _x: &[f64; 1], _dx: &mut [f64; 1]| Err("no");
    assert_eq!(
        rk4_step(&mut fail, 0.0, &mut [1.0], 0.1),
        Err(StepError::Rhs("no"))
    );
    assert_eq!(
        Sdirk2::default().step(&mut fail, 0.0, &mut [1.0], 0.1),
        Err(StepError::Rhs("no"))
    );
}
