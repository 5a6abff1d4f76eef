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
    let pattern = Equations0::new(model).map_numbers(|v| if v == 0.0 { 0.0 } else { 1.0 });
    format!("{pattern:?} planar: {}", model.is_planar())
}
