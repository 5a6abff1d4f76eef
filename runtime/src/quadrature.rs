//! Gauss-Legendre quadrature: the rule that turns the mass and stiffness integrals of
//! eqs. (5), (14), (16) and (84)-(86) into sums.
//!
//! Hand-written on purpose: the integrals are taken once per model, but over products of beam
//! functions whose second derivative jumps at an interior body-axes origin, so we need a
//! composite rule split at given breakpoints, with nodes and weights to a few ulps
//! and an evaluation loop that does not allocate. No crate we know of offers all three.
//!
//! - [`GaussLegendre`]: the `n`-point rule on `[-1, 1]`, nodes from Newton's method on the
//!   three-term Legendre recurrence (any `n` up to a few hundred);
//! - [`Composite`]: that rule on several equal panels of every piece of `[a, b]` between the
//!   breakpoints, visited point by point with [`Composite::for_each`].

use std::f64::consts::PI;

/// The `n`-point Gauss-Legendre rule on `[-1, 1]`: exact for polynomials of degree `2n - 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussLegendre {
    /// Nodes in increasing order, in `(-1, 1)`; dim `n`.
    pub nodes: Vec<f64>,
    /// Positive weights, summing to 2; dim `n`.
    pub weights: Vec<f64>,
}

/// `(P_n(x), P_n'(x))` from the recurrence `k P_k = (2k-1) x P_{k-1} - (k-1) P_{k-2}`.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let mut p0 = 1.0;
    let mut p1 = x;
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    // NOTE: nodes are interior, so 1 - x^2 > 0 and this form of P_n' is safe.
    let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, dp)
}

impl GaussLegendre {
    /// The `n`-point rule (`n >= 1`). Newton's method from Tricomi's estimate
    /// `cos(pi (i - 1/4) / (n + 1/2))` converges to the last bit in a handful of steps.
    ///
    /// # Panics
    /// If `n == 0` (a programming error, not model data).
    pub fn new(n: usize) -> GaussLegendre {
        assert!(n >= 1, "a Gauss-Legendre rule needs at least one point");
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        let nf = n as f64;
        // Roots are symmetric: compute the positive half and mirror.
        for i in 0..n.div_ceil(2) {
            let mut x = (PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre_and_derivative(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() <= 1e-16 * x.abs().max(1e-300) {
                    break;
                }
            }
            // One more evaluation at the converged node gives the derivative for the weight.
            let (_, d) = legendre_and_derivative(n, x);
            if d.is_finite() {
                dp = d;
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            // Node i counts down from +1; store ascending.
            nodes[n - 1 - i] = x;
            weights[n - 1 - i] = w;
            nodes[i] = -x;
            weights[i] = w;
        }
        if n % 2 == 1 {
            // The middle node is exactly 0.
            nodes[n / 2] = 0.0;
        }
        GaussLegendre { nodes, weights }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: a rule has at least one point.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// `int_a^b f(x) dx` with this rule on one panel.
    pub fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
        let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
        let mut acc = 0.0;
        for (x, w) in self.nodes.iter().zip(&self.weights) {
            acc += w * f(mid + half * x);
        }
        acc * half
    }
}

/// A composite Gauss-Legendre rule on `[a, b]`: the interval is cut at the breakpoints (where the
/// integrand or a derivative may jump) and each piece is split into `panels` equal panels, each
/// integrated with the same [`GaussLegendre`] rule. On integrands smooth on every piece it is
/// accurate to a few ulps (about 1e-14 relative) once the panels resolve the integrand.
#[derive(Debug, Clone, PartialEq)]
pub struct Composite {
    rule: GaussLegendre,
    /// Piece boundaries, increasing: `a`, the interior breakpoints, `b`.
    edges: Vec<f64>,
    panels: usize,
}

impl Composite {
    /// `points`-point Gauss-Legendre on `panels` panels of every piece of `[a, b]` between the
    /// `breakpoints`; breakpoints outside `(a, b)` and repeated ones are ignored.
    ///
    /// # Panics
    /// If `points == 0`, `panels == 0` or `!(a < b)` (programming errors).
    pub fn new(a: f64, b: f64, breakpoints: &[f64], points: usize, panels: usize) -> Composite {
        assert!(a < b, "composite rule needs a < b (got [{a}, {b}])");
        assert!(
            panels >= 1,
            "composite rule needs at least one panel per piece"
        );
        let mut edges = vec![a];
        let mut inner: Vec<f64> = breakpoints
            .iter()
            .copied()
            .filter(|&x| x > a && x < b)
            .collect();
        inner.sort_by(f64::total_cmp);
        inner.dedup();
        edges.extend(inner);
        edges.push(b);
        Composite {
            rule: GaussLegendre::new(points),
            edges,
            panels,
        }
    }

    /// Number of evaluation points.
    pub fn len(&self) -> usize {
        (self.edges.len() - 1) * self.panels * self.rule.len()
    }

    /// Always false: a rule has at least one point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Calls `f(x, w)` for every node `x` and its weight `w`; `sum w f(x)` is the integral.
    /// Does not allocate. A node never sits on a breakpoint.
    pub fn for_each(&self, mut f: impl FnMut(f64, f64)) {
        for piece in self.edges.windows(2) {
            let (p0, p1) = (piece[0], piece[1]);
            let h = (p1 - p0) / self.panels as f64;
            for j in 0..self.panels {
                // Panel ends from the piece ends, so the last panel ends exactly on p1.
                let a = p0 + j as f64 * h;
                let b = if j + 1 == self.panels {
                    p1
                } else {
                    p0 + (j + 1) as f64 * h
                };
                let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
                for (x, w) in self.rule.nodes.iter().zip(&self.rule.weights) {
                    f(mid + half * x, w * half);
                }
            }
        }
    }

    /// `int_a^b f(x) dx`.
    pub fn integrate(&self, mut f: impl FnMut(f64) -> f64) -> f64 {
        let mut acc = 0.0;
        self.for_each(|x, w| acc += w * f(x));
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_two_and_nodes_are_symmetric() {
        for n in [1, 2, 3, 7, 20, 64, 100, 300] {
            let g = GaussLegendre::new(n);
            let s: f64 = g.weights.iter().sum();
            assert!((s - 2.0).abs() < 1e-14, "n={n}: sum of weights {s}");
            for i in 0..n {
                assert_eq!(g.nodes[i], -g.nodes[n - 1 - i]);
                assert!(g.weights[i] > 0.0);
                if i > 0 {
                    assert!(g.nodes[i] > g.nodes[i - 1]);
                }
            }
        }
    }

    #[test]
    fn known_three_point_rule() {
        // Abramowitz & Stegun 25.4.29: +-sqrt(3/5) with 5/9, 0 with 8/9 (to a few ulps:
        // the weight formula loses ~3 ulps through 1 - x^2 and P_{n-1}^2).
        let g = GaussLegendre::new(3);
        assert!((g.nodes[2] - (0.6f64).sqrt()).abs() < 1e-15);
        assert!((g.weights[2] - 5.0 / 9.0).abs() < 1e-15);
        assert!((g.weights[1] - 8.0 / 9.0).abs() < 1e-15);
    }

    #[test]
    fn exact_for_degree_2n_minus_1() {
        for n in [5, 10, 40, 100] {
            let g = GaussLegendre::new(n);
            for deg in [0, 1, 2 * n - 2, 2 * n - 1] {
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                let got = g.integrate(-1.0, 1.0, |x| x.powi(deg as i32));
                assert!(
                    (got - exact).abs() < 2e-15,
                    "n={n} deg={deg}: {got} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn composite_is_accurate_on_smooth_and_kinked_integrands() {
        let c = Composite::new(0.0, 3.0, &[], 20, 4);
        let got = c.integrate(|x| (5.0 * x).cos() * x.exp());
        // int e^x cos(5x) = e^x (cos 5x + 5 sin 5x)/26
        let f = |x: f64| x.exp() * ((5.0 * x).cos() + 5.0 * (5.0 * x).sin()) / 26.0;
        let exact = f(3.0) - f(0.0);
        assert!(((got - exact) / exact).abs() < 1e-14, "{got} vs {exact}");

        // |x| on [-1, 2] is exact with a breakpoint at 0.
        let c = Composite::new(-1.0, 2.0, &[0.0, 5.0, 0.0], 3, 2);
        assert!((c.integrate(f64::abs) - 2.5).abs() < 1e-15);
        assert_eq!(c.len(), 2 * 2 * 3);
    }
}
