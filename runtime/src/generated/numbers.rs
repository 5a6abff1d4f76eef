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
/// `<torquer>.axis.x`.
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
    let parents = |m: &Model| -> Vec<Option<usize>> { m.bodies.iter().map(|b| b.parent).collect() };
    let torquers = |e: &Equations0| -> Vec<usize> { e.torquers.iter().map(|t| t.0).collect() };
    let why = if built.bodies.len() != model.bodies.len() {
        format!(
            "{} bodies where the code has {}",
            model.bodies.len(),
            built.bodies.len()
        )
    } else if parents(built) != parents(model) {
        "another tree (a body's `parent` differs)".to_string()
    } else if a.held != b.held || a.prescribed != b.prescribed {
        "another root: fixed, free or prescribed".to_string()
    } else if built.is_planar() != model.is_planar() {
        format!(
            "the code is for a {} scene and this one is {}",
            if built.is_planar() { "planar" } else { "3-D" },
            if model.is_planar() { "planar" } else { "3-D" }
        )
    } else if torquers(&a) != torquers(&b) {
        "the torquers act on other bodies, or there are more or fewer of them".to_string()
    } else {
        let zero = |e: &Equations0| {
            let mut z = Vec::new();
            e.map_numbers(|v| {
                z.push(v == 0.0);
                v
            });
            z
        };
        let (za, zb) = (zero(&a), zero(&b));
        let names = zero_order_names(model);
        match (0..za.len().min(zb.len())).find(|&k| za[k] != zb[k]) {
            Some(k) => format!(
                "`{}` is {} here and {} in the code's model (a number that is exactly zero is \
                 left out of the code)",
                names.get(k).map_or("a number", String::as_str),
                if zb[k] { "zero" } else { "nonzero" },
                if za[k] { "zero" } else { "nonzero" },
            ),
            None => "another layout of its numbers".to_string(),
        }
    };
    Some(why)
}
