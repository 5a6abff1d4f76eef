//! The Jacobians of the generated module: that of the nonlinear state equation (eqs. 18-19) and
//! that of the perturbed solution (eqs. 57 and 78).

use super::Parts;
use crate::{emit, CodegenError};
use quote::{format_ident, quote};

/// `eqs18_19_jacobian`: the Jacobian of the nonlinear state equation.
pub(super) fn nonlinear(
    f: &serde_json::Value,
    fname: &str,
    out: &mut Parts,
) -> Result<(), CodegenError> {
    out.eqs.push(emit::function(
        f,
        "The Jacobian of the nonlinear state equation from the residual `R = M a - F` of \
             eq. (18): `dkin` = d(kinematic rows (19))/dx, row-major (N_POS x N_X), `dres` = \
             dR/dx on the free velocities at the accelerations `a` (dim N_POS, locked entries \
             0), column-major (N_FREE x N_X). At `a = M^-1 F` the dynamic rows of the \
             Jacobian are `-M^-1 (dres + dres_force du/dx)` \
             (`flexmb_runtime::generated::Scene::jacobian`), `dres_force` = dR/d(force) \
             row-major (N_FREE x N_ACT) at the actuator forces `force` (N), `du/dx` the \
             control law's through the generated sensors (every law). `params`: as \
             `eqs18_19_nonlinear`'s.",
        &[
            quote!(N_X),
            quote!(N_POS),
            quote!(N_TAU),
            quote!(N_ACT),
            quote!(),
        ],
        &[quote!(), quote!(), quote!()],
    )?);
    out.operations
        .push((fname.to_string(), emit::operation_count(f)));
    Ok(())
}

/// `eqs57_78_jacobian_<form>`: the Jacobian of the perturbed solution.
pub(super) fn perturbed(
    f: &serde_json::Value,
    fname: &str,
    form: &str,
    out: &mut Parts,
) -> Result<(), CodegenError> {
    let p = if form == "free_joint" { "N1F" } else { "N1P" };
    let c = |s: &str| format_ident!("{p}_{s}");
    let (cx, cf) = (c("X"), c("FREE"));
    out.eqs.push(emit::function(
        f,
        "The Jacobian of the perturbed solution (eq. 57 and the first-order system (78) \
             of the same form) from its two residuals, `R0 = M0 a0 - b0` (57) on \
             `ZERO.free` and `R1 = M1 e1 - r1` (78) on the form's free velocities, at the \
             rates `a0`, `e1` the right-hand side found: the partial derivatives, row-major \
             but `dres1`, `dkin0` = d(kin0)/dx0, `dres0` = dR0/dx0, `dkin1` = \
             d(kin1)/d[x0; x1], `dkin1_a0` = d(kin1)/da0, `dres1` = dR1/d[x0; x1] \
             (column-major), `dres1_a0` = dR1/da0, \
             `dres1_force` = dR1/d(force). `flexmb_runtime::generated::perturbed` chains \
             them (`da0/dx0 = -M0^-1 dres0`, `de1/dx = -M1^-1 (dres1 + dres1_a0 da0/dx + \
             dres1_force du/dx1)`, `du/dx1` the control law's). `params0`: \
             `eq57_zero_order`'s `params`; `params`: the first-order function's.",
        &[
            quote!(N0_X),
            quote!(N0_POS),
            quote!(#cx),
            quote!(#cf),
            quote!(N_TAU),
            quote!(N_ACT),
            quote!(),
            quote!(),
        ],
        &[
            quote!(),
            quote!(),
            quote!(),
            quote!(),
            quote!(),
            quote!(),
            quote!(),
        ],
    )?);
    out.operations
        .push((fname.to_string(), emit::operation_count(f)));
    Ok(())
}
