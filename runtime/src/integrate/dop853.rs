//! DOP853: the explicit Runge-Kutta pair of order 8(5,3) of Dormand and Prince with its 7th-order
//! continuous extension (Hairer, Norsett & Wanner, *Solving ODEs I*, Sec. II.10; the published
//! coefficients of `DOP853`). Error control by the combined 5th/3rd-order estimate of that code,
//! FSAL within a segment, three extra stages per step only when an output time lies in the step.
//! The step-size control and the segments are the shared driver's (`adaptive.rs`).

// The coefficients below are Hairer's `dop853.f`, digit for digit (30 digits, more than an f64
// holds), so that they can be checked against the published code by eye.
#![allow(clippy::excessive_precision)]

use super::adaptive::Pair;
use super::{IntegrateError, Settings};
use crate::dynamics::Dynamics;

const N_STAGES: usize = 12;

const C: [f64; 16] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
];

/// The non-zero coefficients `a[i][j]` of the 16 stages (12 for the step, 13 is the FSAL stage
/// used by the extension, 14-16 for the dense output), as `(i, j, a_ij)`.
const A: &[(usize, usize, f64)] = &[
    (1, 0, 5.26001519587677318785587544488e-2),
    (2, 0, 1.97250569845378994544595329183e-2),
    (2, 1, 5.91751709536136983633785987549e-2),
    (3, 0, 2.95875854768068491816892993775e-2),
    (3, 2, 8.87627564304205475450678981324e-2),
    (4, 0, 2.41365134159266685502369798665e-1),
    (4, 2, -8.84549479328286085344864962717e-1),
    (4, 3, 9.24834003261792003115737966543e-1),
    (5, 0, 3.7037037037037037037037037037e-2),
    (5, 3, 1.70828608729473871279604482173e-1),
    (5, 4, 1.25467687566822425016691814123e-1),
    (6, 0, 3.7109375e-2),
    (6, 3, 1.70252211019544039314978060272e-1),
    (6, 4, 6.02165389804559606850219397283e-2),
    (6, 5, -1.7578125e-2),
    (7, 0, 3.70920001185047927108779319836e-2),
    (7, 3, 1.70383925712239993810214054705e-1),
    (7, 4, 1.07262030446373284651809199168e-1),
    (7, 5, -1.53194377486244017527936158236e-2),
    (7, 6, 8.27378916381402288758473766002e-3),
    (8, 0, 6.24110958716075717114429577812e-1),
    (8, 3, -3.36089262944694129406857109825),
    (8, 4, -8.68219346841726006818189891453e-1),
    (8, 5, 2.75920996994467083049415600797e1),
    (8, 6, 2.01540675504778934086186788979e1),
    (8, 7, -4.34898841810699588477366255144e1),
    (9, 0, 4.77662536438264365890433908527e-1),
    (9, 3, -2.48811461997166764192642586468),
    (9, 4, -5.90290826836842996371446475743e-1),
    (9, 5, 2.12300514481811942347288949897e1),
    (9, 6, 1.52792336328824235832596922938e1),
    (9, 7, -3.32882109689848629194453265587e1),
    (9, 8, -2.03312017085086261358222928593e-2),
    (10, 0, -9.3714243008598732571704021658e-1),
    (10, 3, 5.18637242884406370830023853209),
    (10, 4, 1.09143734899672957818500254654),
    (10, 5, -8.14978701074692612513997267357),
    (10, 6, -1.85200656599969598641566180701e1),
    (10, 7, 2.27394870993505042818970056734e1),
    (10, 8, 2.49360555267965238987089396762),
    (10, 9, -3.0467644718982195003823669022),
    (11, 0, 2.27331014751653820792359768449),
    (11, 3, -1.05344954667372501984066689879e1),
    (11, 4, -2.00087205822486249909675718444),
    (11, 5, -1.79589318631187989172765950534e1),
    (11, 6, 2.79488845294199600508499808837e1),
    (11, 7, -2.85899827713502369474065508674),
    (11, 8, -8.87285693353062954433549289258),
    (11, 9, 1.23605671757943030647266201528e1),
    (11, 10, 6.43392746015763530355970484046e-1),
    (12, 0, 5.42937341165687622380535766363e-2),
    (12, 5, 4.45031289275240888144113950566),
    (12, 6, 1.89151789931450038304281599044),
    (12, 7, -5.8012039600105847814672114227),
    (12, 8, 3.1116436695781989440891606237e-1),
    (12, 9, -1.52160949662516078556178806805e-1),
    (12, 10, 2.01365400804030348374776537501e-1),
    (12, 11, 4.47106157277725905176885569043e-2),
    (13, 0, 5.61675022830479523392909219681e-2),
    (13, 6, 2.53500210216624811088794765333e-1),
    (13, 7, -2.46239037470802489917441475441e-1),
    (13, 8, -1.24191423263816360469010140626e-1),
    (13, 9, 1.5329179827876569731206322685e-1),
    (13, 10, 8.20105229563468988491666602057e-3),
    (13, 11, 7.56789766054569976138603589584e-3),
    (13, 12, -8.298e-3),
    (14, 0, 3.18346481635021405060768473261e-2),
    (14, 5, 2.83009096723667755288322961402e-2),
    (14, 6, 5.35419883074385676223797384372e-2),
    (14, 7, -5.49237485713909884646569340306e-2),
    (14, 10, -1.08347328697249322858509316994e-4),
    (14, 11, 3.82571090835658412954920192323e-4),
    (14, 12, -3.40465008687404560802977114492e-4),
    (14, 13, 1.41312443674632500278074618366e-1),
    (15, 0, -4.28896301583791923408573538692e-1),
    (15, 5, -4.69762141536116384314449447206),
    (15, 6, 7.68342119606259904184240953878),
    (15, 7, 4.06898981839711007970213554331),
    (15, 8, 3.56727187455281109270669543021e-1),
    (15, 12, -1.39902416515901462129418009734e-3),
    (15, 13, 2.9475147891527723389556272149),
    (15, 14, -9.15095847217987001081870187138),
];

/// Weights of the 8th-order solution (row 12 of `A`).
const B: [(usize, f64); 8] = [
    (0, 5.42937341165687622380535766363e-2),
    (5, 4.45031289275240888144113950566),
    (6, 1.89151789931450038304281599044),
    (7, -5.8012039600105847814672114227),
    (8, 3.1116436695781989440891606237e-1),
    (9, -1.52160949662516078556178806805e-1),
    (10, 2.01365400804030348374776537501e-1),
    (11, 4.47106157277725905176885569043e-2),
];

/// `B - b_hat_3` (the 3rd-order embedded estimate), over stages 0..12.
const E3_CORR: [(usize, f64); 3] = [
    (0, 0.244094488188976377952755905512),
    (8, 0.733846688281611857341361741547),
    (11, 0.220588235294117647058823529412e-1),
];

/// The 5th-order error estimate, over stages 0..12.
const E5: [(usize, f64); 8] = [
    (0, 0.1312004499419488073250102996e-1),
    (5, -0.1225156446376204440720569753e1),
    (6, -0.4957589496572501915214079952),
    (7, 0.1664377182454986536961530415e1),
    (8, -0.3503288487499736816886487290),
    (9, 0.3341791187130174790297318841),
    (10, 0.8192320648511571246570742613e-1),
    (11, -0.2235530786388629525884427845e-1),
];

/// Coefficients of the dense output beyond its first three (over the 16 stages).
const D: [[(usize, f64); 12]; 4] = [
    [
        (0, -0.84289382761090128651353491142e1),
        (5, 0.56671495351937776962531783590),
        (6, -0.30689499459498916912797304727e1),
        (7, 0.23846676565120698287728149680e1),
        (8, 0.21170345824450282767155149946e1),
        (9, -0.87139158377797299206789907490),
        (10, 0.22404374302607882758541771650e1),
        (11, 0.63157877876946881815570249290),
        (12, -0.88990336451333310820698117400e-1),
        (13, 0.18148505520854727256656404962e2),
        (14, -0.91946323924783554000451984436e1),
        (15, -0.44360363875948939664310572000e1),
    ],
    [
        (0, 0.10427508642579134603413151009e2),
        (5, 0.24228349177525818288430175319e3),
        (6, 0.16520045171727028198505394887e3),
        (7, -0.37454675472269020279518312152e3),
        (8, -0.22113666853125306036270938578e2),
        (9, 0.77334326684722638389603898808e1),
        (10, -0.30674084731089398182061213626e2),
        (11, -0.93321305264302278729567221706e1),
        (12, 0.15697238121770843886131091075e2),
        (13, -0.31139403219565177677282850411e2),
        (14, -0.93529243588444783865713862664e1),
        (15, 0.35816841486394083752465898540e2),
    ],
    [
        (0, 0.19985053242002433820987653617e2),
        (5, -0.38703730874935176555105901742e3),
        (6, -0.18917813819516756882830838328e3),
        (7, 0.52780815920542364900561016686e3),
        (8, -0.11573902539959630126141871134e2),
        (9, 0.68812326946963000169666922661e1),
        (10, -0.10006050966910838403183860980e1),
        (11, 0.77771377980534432092869265740),
        (12, -0.27782057523535084065932004339e1),
        (13, -0.60196695231264120758267380846e2),
        (14, 0.84320405506677161018159903784e2),
        (15, 0.11992291136182789328035130030e2),
    ],
    [
        (0, -0.25693933462703749003312586129e2),
        (5, -0.15418974869023643374053993627e3),
        (6, -0.23152937917604549567536039109e3),
        (7, 0.35763911791061412378285349910e3),
        (8, 0.93405324183624310003907691704e2),
        (9, -0.37458323136451633156875139351e2),
        (10, 0.10409964950896230045147246184e3),
        (11, 0.29840293426660503123344363579e2),
        (12, -0.43533456590011143754432175058e2),
        (13, 0.96324553959188282948394950600e2),
        (14, -0.39177261675615439165231486172e2),
        (15, -0.14972683625798562581422125276e3),
    ],
];

/// Where each stage's coefficients start in `A` (sorted by stage): stage `s` has
/// `A[A_START[s]..A_START[s + 1]]`.
const A_START: [usize; 17] = {
    let mut start = [0usize; 17];
    let (mut s, mut k) = (0, 0);
    while s < 17 {
        while k < A.len() && A[k].0 < s {
            k += 1;
        }
        start[s] = k;
        s += 1;
    }
    start
};

/// `acc[i] += c * v[i]` for every `(c, v)` in `terms`, in that order for each component: the
/// same roundings as one sum per component, in passes over whole vectors (two terms per pass)
/// that the compiler vectorizes, instead of a gather across the stage vectors per component.
/// Four lanes at a time where the CPU has AVX2 (each lane does the same operations in the same
/// order, so the result is the same bit for bit), two (SSE2) elsewhere.
fn accumulate(acc: &mut [f64], terms: &[(f64, &[f64])]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { accumulate_avx2(acc, terms) };
    }
    accumulate_lanes(acc, terms)
}

/// [`accumulate_lanes`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn accumulate_avx2(acc: &mut [f64], terms: &[(f64, &[f64])]) {
    accumulate_lanes(acc, terms)
}

/// The body of [`accumulate`].
#[inline(always)]
fn accumulate_lanes(acc: &mut [f64], terms: &[(f64, &[f64])]) {
    let mut pairs = terms.chunks_exact(2);
    for pair in &mut pairs {
        let ((c0, v0), (c1, v1)) = (pair[0], pair[1]);
        for ((a, x0), x1) in acc.iter_mut().zip(v0).zip(v1) {
            *a = (*a + c0 * x0) + c1 * x1;
        }
    }
    for &(c, v) in pairs.remainder() {
        for (a, x) in acc.iter_mut().zip(v) {
            *a += c * x;
        }
    }
}

/// The 16 stages, the new state and the dense-output coefficients of one step.
pub(super) struct Dop853 {
    k: Vec<Vec<f64>>,
    y1: Vec<f64>,
    tmp: Vec<f64>,
    /// `sum_j b_j k_j` of the step (the 8th-order increment over `h`), reused by the error.
    b_sum: Vec<f64>,
    /// `sum_j e5_j k_j`, the 5th-order error estimate over `h`.
    e5_sum: Vec<f64>,
    dense: Vec<Vec<f64>>,
}

impl Dop853 {
    /// Stage `s`: `k[s] = f(t + c_s h, x + h sum_j a_sj k[j])`.
    fn stage<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
        s: usize,
    ) -> Result<(), IntegrateError> {
        self.tmp.copy_from_slice(x);
        let (done, rest) = self.k.split_at_mut(s);
        let mut terms = [(0.0, &[][..]); 16];
        let row = &A[A_START[s]..A_START[s + 1]];
        for (term, &(_, j, a)) in terms.iter_mut().zip(row) {
            *term = (h * a, &done[j][..]);
        }
        accumulate(&mut self.tmp, &terms[..row.len()]);
        sys.rhs(t + C[s] * h, &self.tmp, &mut rest[0])?;
        Ok(())
    }
}

impl Pair for Dop853 {
    const ORDER: i32 = 8;
    const EXPONENT: f64 = 1.0 / 8.0;
    const MAX_GROWTH: f64 = 6.0;
    const MIN_SHRINK: f64 = 0.333;

    fn new(n: usize, _s: &Settings) -> Self {
        Dop853 {
            k: vec![vec![0.0; n]; 16],
            y1: vec![0.0; n],
            tmp: vec![0.0; n],
            b_sum: vec![0.0; n],
            e5_sum: vec![0.0; n],
            dense: vec![vec![0.0; n]; 7],
        }
    }

    fn k0(&mut self) -> &mut [f64] {
        &mut self.k[0]
    }

    fn step<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError> {
        for s in 1..N_STAGES {
            self.stage(sys, t, h, x, s)?;
        }
        self.b_sum.fill(0.0);
        accumulate(&mut self.b_sum, &B.map(|(j, b)| (b, &self.k[j][..])));
        // The error estimate's 5th-order sum, here where the stages are at hand (`error`
        // only reads).
        self.e5_sum.fill(0.0);
        accumulate(&mut self.e5_sum, &E5.map(|(j, e)| (e, &self.k[j][..])));
        for ((y, x), acc) in self.y1.iter_mut().zip(x).zip(&self.b_sum) {
            *y = x + h * acc;
        }
        let (_, rest) = self.k.split_at_mut(N_STAGES);
        sys.rhs(t + h, &self.y1, &mut rest[0])?;
        Ok(N_STAGES)
    }

    fn y1(&self) -> &[f64] {
        &self.y1
    }

    /// From `k[12] = f(t + h, y1)` and the 12th stage (`c = 1`: `k[11]` at the state `tmp`
    /// still holds).
    fn stiffness(&self, h: f64) -> Option<f64> {
        super::adaptive::h_lambda(h, &self.k[12], &self.k[11], &self.y1, &self.tmp)
    }

    const STIFF_BOUND: f64 = 6.1;

    /// 0.8 of the bound, under the 5.97 of the largest half disk in DOP853's region (it leaves
    /// the imaginary axis at 5.97 and the negative real one at 6.4;
    /// `tests::the_stiffness_confirmation_bound_lies_inside_the_stability_region`).
    const STIFF_CONFIRM: f64 = 0.8 * 6.1;

    /// The combined estimate of DOP853: the 5th-order error weighted by the 3rd-order one.
    fn error(&self, h: f64, x: &[f64], s: &Settings) -> f64 {
        let n = x.len();
        // Slices of length `n`, so that the loop has no bounds checks left.
        let (y1, b_sum, e5_sum) = (&self.y1[..n], &self.b_sum[..n], &self.e5_sum[..n]);
        let corr = E3_CORR.map(|(j, c)| (c, &self.k[j][..n]));
        let (mut e5, mut e3) = (0.0, 0.0);
        for i in 0..n {
            let sk = s.scale(x[i], y1[i]);
            let a5 = e5_sum[i];
            // E3 = b - b_hat_3: the 8th-order weights minus the corrections.
            let mut a3 = b_sum[i];
            for &(c, k) in &corr {
                a3 -= c * k[i];
            }
            e5 += (a5 / sk).powi(2);
            e3 += (a3 / sk).powi(2);
        }
        if e5 == 0.0 && e3 == 0.0 {
            0.0
        } else {
            h.abs() * e5 / ((e5 + 0.01 * e3) * n as f64).sqrt()
        }
    }

    /// The 7th-order continuous extension: three more stages, then seven coefficient vectors.
    fn prepare_dense<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError> {
        for s in 13..16 {
            self.stage(sys, t, h, x, s)?;
        }
        for (i, &xi) in x.iter().enumerate() {
            let dy = self.y1[i] - xi;
            let (f_old, f_new) = (self.k[0][i], self.k[12][i]);
            self.dense[0][i] = dy;
            self.dense[1][i] = h * f_old - dy;
            self.dense[2][i] = 2.0 * dy - h * (f_new + f_old);
        }
        for (r, row) in D.iter().enumerate() {
            let acc = &mut self.dense[3 + r];
            acc.fill(0.0);
            accumulate(acc, &row.map(|(j, d)| (d, &self.k[j][..])));
            for a in acc.iter_mut() {
                *a *= h;
            }
        }
        Ok(3)
    }

    fn dense(&self, th: f64, x: &[f64], out: &mut [f64]) {
        // `y = th (d0 + (1 - th) (d1 + th (d2 + ... + th d6)))`, innermost first, on slices of
        // length `n` (no bounds checks left in the loop).
        let n = out.len();
        let d: [&[f64]; 7] = std::array::from_fn(|r| &self.dense[r][..n]);
        let x = &x[..n];
        let th1 = 1.0 - th;
        for (i, o) in out.iter_mut().enumerate() {
            let mut y = 0.0;
            for (r, f) in d.iter().rev().enumerate() {
                y += f[i];
                y *= if r % 2 == 0 { th } else { th1 };
            }
            *o = x[i] + y;
        }
    }

    fn accept(&mut self) {
        let (k0, rest) = self.k.split_at_mut(1);
        k0[0].copy_from_slice(&rest[N_STAGES - 1]);
    }
}

#[cfg(test)]
mod tests {
    use super::{Dop853, Pair, A, B, N_STAGES};
    use nalgebra::Complex;

    /// DOP853's stability function `R(z) = 1 + z b^T (I - z A)^-1 1` at `z`, from the tableau.
    fn stability(z: Complex<f64>) -> Complex<f64> {
        // Stage values of `y' = lambda y` from y = 1, h lambda = z: g_i = 1 + z sum_j a_ij g_j.
        let mut g = [Complex::new(0.0, 0.0); N_STAGES];
        for i in 0..N_STAGES {
            let mut acc = Complex::new(0.0, 0.0);
            for &(_, j, a) in A.iter().filter(|e| e.0 == i) {
                acc += g[j] * a;
            }
            g[i] = Complex::new(1.0, 0.0) + z * acc;
        }
        Complex::new(1.0, 0.0) + z * B.iter().map(|&(j, b)| g[j] * b).sum::<Complex<f64>>()
    }

    /// The bound under which the stiffness check sets a mark aside, `STIFF_CONFIRM` = 4.88, lies
    /// inside DOP853's stability region on the whole left half disk of that radius, with room:
    /// the region reaches 5.9 on the imaginary axis and beyond 6 on the negative real one, and
    /// leaves it soon after (so the bound is not far below the region's edge either).
    #[test]
    fn the_stiffness_confirmation_bound_lies_inside_the_stability_region() {
        let r = Dop853::STIFF_CONFIRM;
        for k in 0..=180 {
            let angle = std::f64::consts::FRAC_PI_2 * (1.0 + k as f64 / 180.0);
            for m in 1..=100 {
                let z = Complex::from_polar(r * m as f64 / 100.0, angle);
                assert!(stability(z).norm() <= 1.0 + 1e-12, "|R({z})| > 1");
            }
        }
        // The edge on the imaginary axis, between 5.9 and 6.0.
        assert!(stability(Complex::new(0.0, 5.9)).norm() < 1.0);
        assert!(stability(Complex::new(0.0, 6.0)).norm() > 1.0);
        // The tableau is DOP853's: R agrees with exp(z) to 8th order near 0.
        let z = Complex::new(-0.05, 0.03);
        assert!((stability(z) - z.exp()).norm() < 1e-13);
    }
}
