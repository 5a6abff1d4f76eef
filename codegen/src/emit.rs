//! Rust source from CasADi instruction lists: one straight-line function per CasADi `Function`,
//! in static single assignment form (CasADi reuses its work slots; every instruction here gets a
//! fresh `let`, which is what LLVM optimizes best), plus the module's size constants.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;
use serde_json::Value;

use crate::CodegenError;

fn ident(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

fn num(v: f64) -> TokenStream {
    // NOTE: `Literal::f64_unsuffixed` prints the shortest representation that round-trips.
    let lit = Literal::f64_unsuffixed(v.abs());
    if v.is_sign_negative() {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

/// An index literal without the `usize` suffix quote would give it.
pub fn index(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

fn bad(what: impl Into<String>) -> CodegenError {
    CodegenError::Script(what.into())
}

/// Emits one function `name(inputs.., outputs..)` from the JSON of `expand.py::instructions`.
/// Inputs are `&[f64; N]`, outputs `&mut [f64; N]` with the given size constants (`&mut [f64]`
/// for an empty size).
pub fn function(
    f: &Value,
    doc: &str,
    input_sizes: &[TokenStream],
    output_sizes: &[TokenStream],
) -> Result<TokenStream, CodegenError> {
    let name = ident(
        f["name"]
            .as_str()
            .ok_or_else(|| bad("function without a name"))?,
    );
    let inputs: Vec<Ident> = f["inputs"]
        .as_array()
        .ok_or_else(|| bad("no inputs"))?
        .iter()
        .map(|i| ident(i["name"].as_str().unwrap_or("input")))
        .collect();
    let outputs = f["outputs"].as_array().ok_or_else(|| bad("no outputs"))?;
    let out_names: Vec<Ident> = outputs
        .iter()
        .map(|o| ident(o["name"].as_str().unwrap_or("output")))
        .collect();
    let rows: Vec<Vec<usize>> = outputs
        .iter()
        .map(|o| {
            o["rows"]
                .as_array()
                .map(|r| {
                    r.iter()
                        .filter_map(Value::as_u64)
                        .map(|v| v as usize)
                        .collect()
                })
                .unwrap_or_default()
        })
        .collect();
    let mut body = Vec::new();
    // Output entries that are structurally zero in this scene.
    for (k, o) in outputs.iter().enumerate() {
        let size = o["size"].as_u64().unwrap_or(0) as usize;
        let out = &out_names[k];
        let mut written = vec![false; size];
        for &r in &rows[k] {
            written[r] = true;
        }
        for (r, _) in written.iter().enumerate().filter(|(_, w)| !**w) {
            let r = index(r);
            body.push(quote!(#out[#r] = 0.0;));
        }
    }
    let mut slot: Vec<Option<Ident>> = Vec::new();
    let ops = f["ops"].as_array().ok_or_else(|| bad("no ops"))?;
    let mut count = 0usize;
    for (k, op) in ops.iter().enumerate() {
        let a = op.as_array().ok_or_else(|| bad("bad op"))?;
        let code = a[0].as_str().unwrap_or("");
        let us = |i: usize| a.get(i).and_then(Value::as_u64).unwrap_or(0) as usize;
        let get = |slot: &Vec<Option<Ident>>, i: usize| -> Result<Ident, CodegenError> {
            slot.get(us(i))
                .cloned()
                .flatten()
                .ok_or_else(|| bad(format!("instruction {k} reads an unset work slot")))
        };
        if code == "output" {
            let src = get(&slot, 1)?;
            let out = &out_names[us(2)];
            let row = index(rows[us(2)][us(3)]);
            body.push(quote!(#out[#row] = #src;));
            continue;
        }
        let dst = us(1);
        let w = ident(&format!("w{k}"));
        let expr = match code {
            "const" => num(a[2].as_f64().unwrap_or(0.0)),
            "input" => {
                let inp = &inputs[us(2)];
                let nz = index(us(3));
                quote!(#inp[#nz])
            }
            _ => {
                count += 1;
                let x = get(&slot, 2)?;
                let y = || get(&slot, 3);
                match code {
                    "assign" => quote!(#x),
                    "add" => {
                        let y = y()?;
                        quote!(#x + #y)
                    }
                    "sub" => {
                        let y = y()?;
                        quote!(#x - #y)
                    }
                    "mul" => {
                        let y = y()?;
                        quote!(#x * #y)
                    }
                    "div" => {
                        let y = y()?;
                        quote!(#x / #y)
                    }
                    "pow" => {
                        let y = y()?;
                        quote!(#x.powf(#y))
                    }
                    "min" => {
                        let y = y()?;
                        quote!(#x.min(#y))
                    }
                    "max" => {
                        let y = y()?;
                        quote!(#x.max(#y))
                    }
                    "neg" => quote!(-#x),
                    "sq" => quote!(#x * #x),
                    "twice" => quote!(2.0 * #x),
                    "inv" => quote!(1.0 / #x),
                    "sqrt" => quote!(#x.sqrt()),
                    "sin" => quote!(#x.sin()),
                    "cos" => quote!(#x.cos()),
                    "tan" => quote!(#x.tan()),
                    "exp" => quote!(#x.exp()),
                    "log" => quote!(#x.ln()),
                    "abs" => quote!(#x.abs()),
                    other => return Err(bad(format!("unsupported operation `{other}`"))),
                }
            }
        };
        body.push(quote!(let #w: f64 = #expr;));
        if slot.len() <= dst {
            slot.resize(dst + 1, None);
        }
        slot[dst] = Some(w);
    }
    let params_in = inputs
        .iter()
        .zip(input_sizes)
        .map(|(i, n)| quote!(#i: &[f64; #n]));
    // An empty size: a slice (outputs whose length is a product of the size constants).
    let params_out = out_names.iter().zip(output_sizes).map(|(o, n)| {
        if n.is_empty() {
            quote!(#o: &mut [f64])
        } else {
            quote!(#o: &mut [f64; #n])
        }
    });
    let doc = format!("{doc} Straight-line code, {count} arithmetic operations.");
    Ok(quote! {
        #[doc = #doc]
        #[inline(never)]
        pub fn #name(#(#params_in,)* #(#params_out,)*) {
            #(#body)*
        }
    })
}

/// Number of arithmetic operations (instructions other than inputs, outputs and constants).
pub fn operation_count(f: &Value) -> usize {
    f["ops"].as_array().map_or(0, |ops| {
        ops.iter()
            .filter(|o| {
                !matches!(
                    o.get(0).and_then(Value::as_str),
                    Some("input" | "output" | "const")
                )
            })
            .count()
    })
}

/// The entries of input `input` that the function reads (sorted): a held-at-zero state entry is
/// absent.
pub fn input_reads(f: &Value, input: u64) -> Vec<usize> {
    let mut v: Vec<usize> = f["ops"].as_array().map_or(Vec::new(), |ops| {
        ops.iter()
            .filter_map(Value::as_array)
            .filter(|o| o.first().and_then(Value::as_str) == Some("input"))
            .filter(|o| o.get(2).and_then(Value::as_u64) == Some(input))
            .filter_map(|o| o.get(3).and_then(Value::as_u64))
            .map(|i| i as usize)
            .collect()
    });
    v.sort_unstable();
    v.dedup();
    v
}
