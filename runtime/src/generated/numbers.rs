//! The model's numbers that generated code takes as inputs (`params`), and the structure that
//! decides the code itself.
//!
//! The generator traces the runtime's formulation with every number of the model an input,
//! except the numbers that are exactly zero: those stay the constant 0, so that the terms they
//! multiply vanish from the generated code. The generated code of a model therefore serves
//! every model with the same structure (the tree, the held velocities, the torquers' bodies,
//! planarity, and which numbers are zero), whatever its other numbers: [`zero_order`] fills its
//! inputs from the model at run time, and [`zero_order_structure`] says whether it fits.

use crate::model::Model;
use crate::nonlinear::Nonlinear;
use crate::zero_order::Equations0;

/// The inputs `params` of the generated zero-order function (`eq57_zero_order`) for `model`:
/// the nonzero numbers of [`Equations0`], in the order of [`Equations0::map_numbers`].
pub fn zero_order(model: &Model) -> Vec<f64> {
    let mut params = Vec::new();
    Equations0::new(model).map_numbers(|v| {
        if v != 0.0 {
            params.push(v);
        }
        v
    });
    params
}

/// What the generated zero-order code of `model` is built from besides [`zero_order`]'s numbers,
/// as text: two models with the same text run on the same generated zero-order function.
pub fn zero_order_structure(model: &Model) -> String {
    structure_of(&Equations0::new(model), model)
}

/// [`zero_order_structure`] from the model's equations, formed once by the caller.
fn structure_of(eqs: &Equations0, model: &Model) -> String {
    let pattern = eqs.map_numbers(|v| if v == 0.0 { 0.0 } else { 1.0 });
    format!("{pattern:?} planar: {}", model.is_planar())
}

/// The name of each number of [`Equations0::map_numbers`] for `model`, in its order:
/// `<body>.mass`, `<body>.S0.x`, `<body>.J0.xy` (row x, column y), `<body>.hinge.x`,
/// `<torquer>.axis.x`, `simulation.gravity.x`.
pub fn zero_order_names(model: &Model) -> Vec<String> {
    const XYZ: [&str; 3] = ["x", "y", "z"];
    let mut names = Vec::new();
    for b in &model.bodies {
        names.push(format!("{}.mass", b.name));
        names.extend(XYZ.map(|a| format!("{}.S0.{a}", b.name)));
        // Column-major, as nalgebra maps a matrix.
        for c in XYZ {
            names.extend(XYZ.map(|r| format!("{}.J0.{r}{c}", b.name)));
        }
    }
    for b in &model.bodies {
        names.extend(XYZ.map(|a| format!("{}.hinge.{a}", b.name)));
    }
    for t in &model.torquers {
        names.extend(XYZ.map(|a| format!("{}.axis.{a}", t.name)));
    }
    names.extend(XYZ.map(|a| format!("simulation.gravity.{a}")));
    names
}

/// What keeps the generated zero-order code built from `built` off `model` (`None`: it
/// serves it, [`zero_order_structure`]): the first structural difference, in words.
pub fn zero_order_difference(built: &Model, model: &Model) -> Option<String> {
    // The equations (and their integrals' quadrature) once per model.
    let (a, b) = (Equations0::new(built), Equations0::new(model));
    if structure_of(&a, built) == structure_of(&b, model) {
        return None;
    }
    let torquers = |e: &Equations0| -> Vec<usize> { e.torquers.iter().map(|t| t.0).collect() };
    let zeros = |e: &Equations0| {
        let mut z = Vec::new();
        e.map_numbers(|v| {
            z.push(v == 0.0);
            v
        });
        z
    };
    Some(
        tree_difference(built, model)
            .or_else(|| {
                (a.held != b.held || a.prescribed != b.prescribed).then(|| ROOT.to_string())
            })
            .or_else(|| (torquers(&a) != torquers(&b)).then(|| TORQUERS.to_string()))
            .unwrap_or_else(|| zero_difference(&zeros(&a), &zeros(&b), &zero_order_names(model))),
    )
}

const ROOT: &str = "another root: fixed, free or prescribed";
const TORQUERS: &str = "the torquers act on other bodies, or there are more or fewer of them";

/// The tree's difference of `model` from `built`, in words: the number of bodies, a parent,
/// planarity.
fn tree_difference(built: &Model, model: &Model) -> Option<String> {
    let parents = |m: &Model| -> Vec<Option<usize>> { m.bodies.iter().map(|b| b.parent).collect() };
    let kind = |planar: bool| if planar { "planar" } else { "3-D" };
    if built.bodies.len() != model.bodies.len() {
        Some(format!(
            "{} bodies where the code has {}",
            model.bodies.len(),
            built.bodies.len()
        ))
    } else if parents(built) != parents(model) {
        Some("another tree (a body's `parent` differs)".to_string())
    } else if built.is_planar() != model.is_planar() {
        Some(format!(
            "the code is for a {} scene and this one is {}",
            kind(built.is_planar()),
            kind(model.is_planar())
        ))
    } else {
        None
    }
}

/// The first number that is zero in one of the zero patterns `built` (the code's model) and
/// `here` (the model run) and not in the other, in words (`names` in the patterns' order).
fn zero_difference(built: &[bool], here: &[bool], names: &[String]) -> String {
    match (0..built.len().min(here.len())).find(|&k| built[k] != here[k]) {
        Some(k) => format!(
            "`{}` is {} here and {} in the code's model (a number that is exactly zero is left \
             out of the code)",
            names.get(k).map_or("a number", String::as_str),
            if here[k] { "zero" } else { "nonzero" },
            if built[k] { "zero" } else { "nonzero" },
        ),
        None => "another layout of its numbers".to_string(),
    }
}

/// The inputs `numbers` of the generated nonlinear family's `eqs18_19_params` for `model`: the
/// nonzero numbers of [`Nonlinear`], in the order of [`Nonlinear::map_numbers`]. Every
/// generated function built on the nonlinear formulation (the nonlinear solution, its
/// Jacobian, the sensors, both first-order forms and the perturbed Jacobians) takes the
/// `params` computed from them.
pub fn nonlinear(model: &Model) -> Vec<f64> {
    let mut params = Vec::new();
    Nonlinear::new(model).map_numbers(|v| {
        if v != 0.0 {
            params.push(v);
        }
        v
    });
    params
}

/// The numbers of [`Nonlinear::map_numbers`] that are exactly zero, in its order.
fn nonlinear_zeros(nl: &Nonlinear) -> Vec<bool> {
    let mut z = Vec::new();
    nl.map_numbers(|v| {
        z.push(v == 0.0);
        v
    });
    z
}

/// What the generated nonlinear-family code of `model` is built from besides [`nonlinear`]'s
/// numbers, as text: the tree, each body's elastic coordinates, the held velocities, a
/// prescribed root, geometric stiffening, the torquers' and actuators' bodies, planarity and
/// which numbers are zero.
pub fn nonlinear_structure(model: &Model) -> String {
    structure_nl(&Nonlinear::new(model), model)
}

fn structure_nl(nl: &Nonlinear, model: &Model) -> String {
    let zeros: String = (nonlinear_zeros(nl).iter())
        .map(|&z| if z { '0' } else { '1' })
        .collect();
    format!(
        "parents {:?} n_q {:?} locked {:?} prescribed {} stiffening {} torquers {:?} actuators \
         {:?} planar {} numbers {zeros}",
        nl.parent,
        nl.layout.n_q,
        nl.locked,
        nl.prescribed.is_some(),
        nl.stiffening,
        nl.torquers.iter().map(|t| t.0.body).collect::<Vec<_>>(),
        nl.actuators.iter().map(|a| a.body).collect::<Vec<_>>(),
        model.is_planar(),
    )
}

/// The name of each number of [`Nonlinear::map_numbers`] for `model`, in its order.
pub fn nonlinear_names(model: &Model) -> Vec<String> {
    const XYZ: [&str; 3] = ["x", "y", "z"];
    let nl = Nonlinear::new(model);
    let matrix = |names: &mut Vec<String>, what: &str, m: &nalgebra::DMatrix<f64>| {
        for c in 0..m.ncols() {
            for r in 0..m.nrows() {
                names.push(format!("{what}[{r},{c}]"));
            }
        }
    };
    let mut names = Vec::new();
    for (s, sub) in nl.subs.iter().enumerate() {
        names.extend(sub.ig.number_names(&nl.names[s]));
    }
    for (s, name) in nl.names.iter().enumerate() {
        names.extend(XYZ.map(|a| format!("{name}.hinge.{a}")));
        matrix(&mut names, &format!("{name}.Phi_hinge"), &nl.phi_hinge[s]);
        matrix(&mut names, &format!("{name}.Psi_hinge"), &nl.psi_hinge[s]);
    }
    let loads = (model.torquers.iter().map(|t| &t.name))
        .zip(nl.torquers.iter().map(|t| &t.0))
        .chain(model.actuators.iter().map(|a| &a.name).zip(&nl.actuators));
    for (name, load) in loads {
        names.extend(XYZ.map(|a| format!("{name}.point.{a}")));
        names.extend(XYZ.map(|a| format!("{name}.direction.{a}")));
        matrix(&mut names, &format!("{name}.shape"), &load.shape);
    }
    names.extend(XYZ.map(|a| format!("simulation.gravity.{a}")));
    names
}

/// What keeps the generated nonlinear-family code built from `built` off `model` (`None`: it
/// serves it, [`nonlinear_structure`]): the first structural difference, in words.
pub fn nonlinear_difference(built: &Model, model: &Model) -> Option<String> {
    let (a, b) = (Nonlinear::new(built), Nonlinear::new(model));
    if structure_nl(&a, built) == structure_nl(&b, model) {
        return None;
    }
    let torquers = |n: &Nonlinear| n.torquers.iter().map(|t| t.0.body).collect::<Vec<_>>();
    let actuators = |n: &Nonlinear| n.actuators.iter().map(|t| t.body).collect::<Vec<_>>();
    let differs = |yes: bool, why: &str| yes.then(|| why.to_string());
    Some(
        tree_difference(built, model)
            .or_else(|| {
                differs(
                    a.layout.n_q != b.layout.n_q,
                    "another number of shape functions or bending directions on a body",
                )
            })
            .or_else(|| {
                let root = a.locked != b.locked || a.prescribed.is_some() != b.prescribed.is_some();
                differs(root, ROOT)
            })
            .or_else(|| {
                differs(
                    a.stiffening != b.stiffening,
                    "`geometric_stiffening` differs",
                )
            })
            .or_else(|| differs(torquers(&a) != torquers(&b), TORQUERS))
            .or_else(|| {
                differs(
                    actuators(&a) != actuators(&b),
                    "the actuators act on other bodies, or there are more or fewer of them",
                )
            })
            .unwrap_or_else(|| {
                zero_difference(
                    &nonlinear_zeros(&a),
                    &nonlinear_zeros(&b),
                    &nonlinear_names(model),
                )
            }),
    )
}

/// The two families of generated functions that take the model's numbers as inputs: the zero
/// order (`eq57_zero_order`, its `params` from `eq57_zero_order_params`) and everything built on
/// the nonlinear formulation (`eqs18_19_params`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    Zero,
    Nonlinear,
}

impl Family {
    /// The numbers the family's `params` function reads for `model`.
    pub fn numbers(self, model: &Model) -> Vec<f64> {
        match self {
            Family::Zero => zero_order(model),
            Family::Nonlinear => nonlinear(model),
        }
    }

    /// What decides the family's code of `model` besides its numbers, as text.
    pub fn structure(self, model: &Model) -> String {
        match self {
            Family::Zero => zero_order_structure(model),
            Family::Nonlinear => nonlinear_structure(model),
        }
    }

    /// What keeps the family's code built from `built` off `model` (`None`: it serves it).
    pub fn difference(self, built: &Model, model: &Model) -> Option<String> {
        match self {
            Family::Zero => zero_order_difference(built, model),
            Family::Nonlinear => nonlinear_difference(built, model),
        }
    }

    /// The family in words, for messages.
    pub fn what(self) -> &'static str {
        match self {
            Family::Zero => "zero-order",
            Family::Nonlinear => "nonlinear",
        }
    }
}
