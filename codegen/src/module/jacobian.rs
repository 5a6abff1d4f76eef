//! The Jacobians of the generated module: that of the nonlinear state equation (eqs. 18-19), that
//! of the perturbed solution (eqs. 57 and 78) and, over the size limit, its parts and the wrapper
//! that calls them.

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
             control law's through the generated sensors (every law).",
        &[quote!(N_X), quote!(N_POS), quote!(N_TAU), quote!(N_ACT)],
        &[quote!(), quote!(), quote!()],
    )?);
    out.operations
        .push((fname.to_string(), emit::operation_count(f)));
    Ok(())
}

/// The parts of a perturbed Jacobian over the size limit (`expand_perturbed_jacobian`):
/// `<name>_head` (every output but `dres1`) and `<name>_dres1_<c0>_<c1>` (a block of
/// `dres1`'s columns); [`split_wrapper`] calls them from `<name>`.
pub(super) fn perturbed_part(
    f: &serde_json::Value,
    fname: &str,
    (form, part): (&str, &str),
    out: &mut Parts,
) -> Result<(), CodegenError> {
    let p = if form == "free_joint" { "N1F" } else { "N1P" };
    let c = |s: &str| format_ident!("{p}_{s}");
    let (cx, cf) = (c("X"), c("FREE"));
    let (doc, outs) = if part == "_head" {
        (
            format!(
                "Part of `eqs57_78_jacobian_{form}` (over flexmb-codegen's size limit, \
                     generated in parts each under it): every output but `dres1`, as there."
            ),
            vec![quote!(); 6],
        )
    } else {
        (
            format!(
                "Part of `eqs57_78_jacobian_{form}` (over flexmb-codegen's size limit, \
                     generated in parts each under it): the columns{} of `dres1` = \
                     dR1/d[x0; x1], column-major.",
                part.trim_start_matches("_dres1").replace('_', " ")
            ),
            vec![quote!()],
        )
    };
    out.eqs.push(emit::function(
        f,
        &doc,
        &[
            quote!(N0_X),
            quote!(N0_POS),
            quote!(#cx),
            quote!(#cf),
            quote!(N_TAU),
            quote!(N_ACT),
        ],
        &outs,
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
             dres1_force du/dx1)`, `du/dx1` the control law's).",
        &[
            quote!(N0_X),
            quote!(N0_POS),
            quote!(#cx),
            quote!(#cf),
            quote!(N_TAU),
            quote!(N_ACT),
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

/// `eqs57_78_jacobian_<form>` of a scene whose perturbed Jacobian is over the size limit: the
/// same signature as the whole function, calling its parts (`expand_perturbed_jacobian`): the
/// head for every output but `dres1`, then each block of `dres1`'s columns into its contiguous
/// (column-major) slice.
pub(super) fn split_wrapper(
    sp: &serde_json::Value,
) -> Result<proc_macro2::TokenStream, CodegenError> {
    let bad = |what: &str| CodegenError::Script(format!("bad split entry: {what}"));
    let name = sp["name"].as_str().ok_or_else(|| bad("name"))?;
    let form = name
        .strip_prefix("eqs57_78_jacobian_")
        .ok_or_else(|| bad("name"))?;
    let p = if form == "free_joint" { "N1F" } else { "N1P" };
    let (cx, cf) = (format_ident!("{p}_X"), format_ident!("{p}_FREE"));
    let id = format_ident!("{name}");
    let head = format_ident!("{}", sp["head"].as_str().ok_or_else(|| bad("head"))?);
    let blocks = sp["blocks"].as_array().ok_or_else(|| bad("blocks"))?;
    let calls = blocks
        .iter()
        .map(|b| {
            let f = format_ident!("{}", b[0].as_str().ok_or_else(|| bad("block"))?);
            let (c0, c1) = (b[1].as_u64().unwrap_or(0), b[2].as_u64().unwrap_or(0));
            let [c0, c1] = [c0, c1].map(|c| emit::index(c as usize));
            Ok(quote! {
                #f(x0, a0, x1, e1, tau, force, &mut dres1[#c0 * #cf..#c1 * #cf]);
            })
        })
        .collect::<Result<Vec<_>, CodegenError>>()?;
    let doc = format!(
        "The Jacobian of the perturbed solution ({form}), as `eqs57_78_jacobian_<form>` of a \
         smaller scene (`dres1` column-major): its {} instructions are over flexmb-codegen's \
         size limit, so it is generated in {} parts each under it (`{}` and the column blocks \
         of `dres1`), which this calls in turn.",
        sp["whole"],
        blocks.len() + 1,
        sp["head"].as_str().unwrap_or("")
    );
    Ok(quote! {
        #[doc = #doc]
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        pub fn #id(
            x0: &[f64; N0_X],
            a0: &[f64; N0_POS],
            x1: &[f64; #cx],
            e1: &[f64; #cf],
            tau: &[f64; N_TAU],
            force: &[f64; N_ACT],
            dkin0: &mut [f64],
            dres0: &mut [f64],
            dkin1: &mut [f64],
            dkin1_a0: &mut [f64],
            dres1: &mut [f64],
            dres1_a0: &mut [f64],
            dres1_force: &mut [f64],
        ) {
            #head(x0, a0, x1, e1, tau, force, dkin0, dres0, dkin1, dkin1_a0, dres1_a0, dres1_force);
            #(#calls)*
        }
    })
}
