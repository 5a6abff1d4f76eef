//! Numbers of a valid model that lie outside what real structures have, with the unit slip
//! each most likely is (a diameter in mm, a modulus in GPa, an angle in degrees): the warnings
//! `flexmb check` prints. An unusual value can be meant, so none of them refuses the file.
//!
//! The ranges are those of structural materials and of the structures the formulation models:
//! densities from foams (about 30 kg/m^3) to osmium (22 600), Young's moduli from elastomers
//! (about 1 MPa) to diamond (1 200 GPa); Euler-Bernoulli beams, which leave out shear and rotary
//! inertia, slender (length over diameter above about 10); small elastic deflections; structural
//! damping ratios of a few percent.

use crate::integrals::Integrals;
use crate::model::{BodyKind, Model};

/// One warning: where (`body `beam2`, `youngs_modulus``) and what, with the likely slip.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    pub place: String,
    pub message: String,
}

/// The range of densities (kg/m^3) of structural materials.
pub const DENSITY: (f64, f64) = (30.0, 23_000.0);
/// The range of Young's moduli (Pa) of structural materials.
pub const MODULUS: (f64, f64) = (1e6, 1.2e12);
/// The slenderness `length / diameter` below which Euler-Bernoulli theory errs (shear and
/// rotary inertia), and above which a beam is a thread.
pub const SLENDERNESS: (f64, f64) = (10.0, 1e4);
/// The range of body masses (kg) of the structures modelled here (a 1 g sensor to ten times the
/// International Space Station's 420 t).
pub const MASS: (f64, f64) = (1e-3, 4.2e6);
/// The largest structural damping ratio of built structures: bolted and jointed ones reach a
/// few percent, added dampers some ten; a ratio above this reads as a percentage.
pub const DAMPING: f64 = 0.2;
/// The strongest gravity (m/s^2) of the bodies structures stand on or orbit: Jupiter's cloud
/// tops have 24.8.
pub const GRAVITY: f64 = 30.0;
/// The largest initial elastic deflection, as a share of the beam's length, of the
/// small-deflection formulation.
pub const DEFLECTION: f64 = 0.1;

/// `length / diameter` of a beam, or `length / (4 r)` with `r = sqrt(I / A)` the radius of
/// gyration of its section (the same for a solid circle, `r = d / 4`), the larger `I`; `None`
/// for a `section_table`, which gives no section's shape.
pub fn slenderness(beam: &crate::model::Beam) -> Option<f64> {
    if beam.table.is_some() {
        return None;
    }
    Some(match beam.diameter {
        Some(d) => beam.length / d,
        None => beam.length / (4.0 * (beam.iy.max(beam.iz) / beam.area).sqrt()),
    })
}

/// The warnings of `model`.
pub fn warnings(model: &Model) -> Vec<Warning> {
    let mut out = Vec::new();
    let mut warn = |place: String, message: String| out.push(Warning { place, message });
    let g = model.simulation.gravity.norm();
    if g > GRAVITY {
        let slip = if g / 100.0 <= GRAVITY {
            format!(": in cm/s^2? write {}", short(g / 100.0))
        } else {
            String::new()
        };
        warn(
            "`[simulation]`, `gravity`".to_string(),
            format!(
                "a field of {} m/s^2 is above the {} m/s^2 of any planet's surface{slip}",
                short(g),
                GRAVITY
            ),
        );
    }
    for b in &model.bodies {
        let at = |key: &str| format!("body `{}`, `{key}`", b.name);
        let mass = Integrals::of_body(b).mass;
        if let BodyKind::Beam(bm) = &b.kind {
            // A tabulated section has no material and section of its own to check.
            if bm.table.is_none() {
                if let Some(m) = outside(bm.density, DENSITY, &[(1e3, "g/cm^3")]) {
                    warn(
                        at("density"),
                        format!(
                            "{} kg/m^3 is outside the densities of structural materials \
                         ({:.0}-{:.0} kg/m^3){m}",
                            short(bm.density),
                            DENSITY.0,
                            DENSITY.1
                        ),
                    );
                }
                if let Some(m) = outside(
                    bm.youngs_modulus,
                    MODULUS,
                    &[(1e9, "GPa"), (1e6, "MPa"), (1e3, "kPa")],
                ) {
                    warn(
                        at("youngs_modulus"),
                        format!(
                        "{} Pa is outside the moduli of structural materials (1 MPa-1200 GPa){m}",
                        short(bm.youngs_modulus)
                    ),
                    );
                }
                let s = slenderness(bm).unwrap_or(SLENDERNESS.0);
                let key = if bm.diameter.is_some() {
                    "diameter"
                } else {
                    "iz"
                };
                if let Some(d) = bm.diameter.filter(|&d| d > bm.length) {
                    warn(
                        at("diameter"),
                        format!(
                            "{} m is larger than the beam's length ({} m): in mm? write {}",
                            short(d),
                            short(bm.length),
                            short(d / 1e3)
                        ),
                    );
                } else if s < SLENDERNESS.0 {
                    warn(
                        at(key),
                        format!(
                            "slenderness length/diameter {} is below {}: Euler-Bernoulli theory \
                         leaves out the shear and rotary inertia of so stubby a beam",
                            short(s),
                            SLENDERNESS.0
                        ),
                    );
                } else if s > SLENDERNESS.1 {
                    warn(
                        at(key),
                        format!(
                            "slenderness length/diameter {} is above {}: a thread rather than a \
                         beam (a diameter in m?)",
                            short(s),
                            SLENDERNESS.1
                        ),
                    );
                }
                // No section of area A has a second moment below that of the solid circle.
                let least = bm.area * bm.area / (4.0 * std::f64::consts::PI);
                for (key, i) in [("iy", bm.iy), ("iz", bm.iz)] {
                    if bm.diameter.is_none() && i < 0.99 * least {
                        warn(
                            at(key),
                            format!(
                            "{} m^4 is below what any section of area {} m^2 has (A^2 / (4 pi) \
                             = {} m^4, the solid circle's): are the area and the second \
                             moments in the same units (m^2, m^4)?",
                            short(i),
                            short(bm.area),
                            short(least)
                        ),
                        );
                    }
                }
            }
            let spins = !(model.is_planar() || (b.parent.is_none() && model.root_held()));
            if bm
                .table
                .as_ref()
                .is_some_and(|t| t.rho_iy.iter().all(|&v| v == 0.0))
                && spins
            {
                warn(
                    at("section_table"),
                    "without `rho_Iy` and `rho_Iz` the beam has no inertia about its own axis, \
                     and in a 3-D scene its free spin about it makes the mass matrix singular: \
                     give the sections' rotary inertia per length (kg m)"
                        .to_string(),
                );
            }
            if let Some(&z) = bm.damping_ratio.iter().find(|&&z| z > DAMPING) {
                let slip = if z <= 100.0 {
                    format!(": a percentage? write {}", short(z / 100.0))
                } else {
                    String::new()
                };
                warn(
                    at("damping_ratio"),
                    format!(
                        "a damping ratio of {} is above the {} of built structures (1 is critical damping){slip}",
                        short(z),
                        DAMPING
                    ),
                );
            }
            // The initial deflection at both ends of the beam.
            let q = &b.initial.q;
            if !q.is_empty() {
                let ig = Integrals::of_body(b);
                let qv = nalgebra::DVector::from_column_slice(q);
                let tip = (bm.xi.iter())
                    .map(|&xi| (ig.phi_at(xi) * &qv).norm())
                    .fold(0.0, f64::max);
                if tip > DEFLECTION * bm.length {
                    warn(
                        at("initial.q"),
                        format!(
                            "an initial deflection of {} m at an end of the {} m beam is more \
                             than {:.0} % of its length, beyond small deflections (q in mm?)",
                            short(tip),
                            short(bm.length),
                            100.0 * DEFLECTION
                        ),
                    );
                }
            }
        }
        if !(MASS.0..=MASS.1).contains(&mass) {
            let what = match &b.kind {
                BodyKind::Beam(_) => "(from its section, length and density: check their units)",
                BodyKind::Rigid(_) => "(in g?)",
                BodyKind::Modal(_) => "(the sum of its file's nodal masses: in g?)",
            };
            warn(
                at("mass"),
                format!(
                    "a body of {} kg is outside {}-{} kg {what}",
                    short(mass),
                    short(MASS.0),
                    short(MASS.1)
                ),
            );
        }
        // An angle of more than a turn reads as degrees.
        let theta = b.initial.theta;
        for (k, &a) in theta.iter().enumerate() {
            if a.abs() > std::f64::consts::TAU {
                warn(
                    at(&format!("initial.theta[{k}]")),
                    format!(
                        "{} rad is {:.2} turns: in degrees? write {}",
                        short(a),
                        a / std::f64::consts::TAU,
                        short(a.to_radians())
                    ),
                );
            }
        }
    }
    out
}

/// `None` where `v` is in `range`, else the likely slip: the first unit of `units` (`(factor
/// to SI, name)`) that brings `v` into the range.
fn outside(v: f64, range: (f64, f64), units: &[(f64, &str)]) -> Option<String> {
    if (range.0..=range.1).contains(&v) {
        return None;
    }
    Some(
        units
            .iter()
            .find(|(f, _)| (range.0..=range.1).contains(&(v * f)))
            .map(|(f, name)| format!(": in {name}? write {}", short(v * f)))
            .unwrap_or_default(),
    )
}

/// A number as the warnings print it: 4 significant digits (4 decimals between 1e-3 and 1e6, else
/// exponent form), trailing zeros dropped.
fn short(v: f64) -> String {
    let trim = |s: &str| s.trim_end_matches('0').trim_end_matches('.').to_string();
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        let s = format!("{v:.3e}");
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exponent}", trim(mantissa))
    } else {
        trim(&format!("{v:.4}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beam(edit: &str) -> Vec<Warning> {
        let text = format!(
            "name = \"w\"\n[simulation]\nt_end = 1.0\noutput_step = 0.1\n[[body]]\n\
             name = \"arm\"\nkind = \"beam\"\nfixed = true\nxi = [0.0, 1.0]\n\
             bending = [\"y\"]\nshape_functions = [\"CF1\", \"CF2\"]\n{edit}\n"
        );
        warnings(&Model::from_str(&text, "w.toml").unwrap())
    }
    const ALUMINIUM: &str = "length = 10.0\ndiameter = 0.032\ndensity = 2700.0\n\
                             youngs_modulus = 70e9";

    #[test]
    fn a_plausible_beam_has_no_warning() {
        assert_eq!(beam(ALUMINIUM), vec![]);
    }

    #[test]
    fn each_unit_slip_gets_its_warning() {
        let slip = |from: &str, to: &str| beam(&ALUMINIUM.replace(from, to));
        let w = slip("youngs_modulus = 70e9", "youngs_modulus = 70");
        assert!(
            w[0].place.contains("youngs_modulus") && w[0].message.contains("in GPa? write 7e10"),
            "{w:?}"
        );
        let w = slip("density = 2700.0", "density = 2.7");
        assert!(
            w.iter()
                .any(|w| w.message.contains("in g/cm^3? write 2700")),
            "{w:?}"
        );
        let w = slip("diameter = 0.032", "diameter = 32");
        assert!(
            w.iter().any(|w| w.message.contains("in mm? write 0.032")),
            "{w:?}"
        );
        assert!(w.iter().any(|w| w.place.contains("mass")), "{w:?}");
        let w = beam(&format!(
            "{ALUMINIUM}\ninitial = {{ theta = [0.0, 0.0, 180.0] }}"
        ));
        assert!(w[0].message.contains("in degrees? write 3.1416"), "{w:?}");
        let w = beam(&format!("{ALUMINIUM}\ninitial = {{ q = [2.0, 0.0] }}"));
        assert!(w[0].place.contains("initial.q"), "{w:?}");
    }
}
