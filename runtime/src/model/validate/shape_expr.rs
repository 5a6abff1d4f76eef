//! The little language of `shape_functions` entries: a beam function (eq. 88) or a linear
//! combination of them, e.g. `"CF1"`, `"CF1 + 0.5*CP1"`, `"0.8*CF2 - CP1"`.
//!
//! ```text
//! combo := [sign] term { sign term }
//! term  := [number ["*"]] function
//! function := ("CF" | "CP") k        k >= 1 (CF: clamped-free, CP: clamped-pinned)
//! ```
//! Blanks between tokens are ignored. Errors carry the byte offset into the string so that the
//! validator can point into the model file.

use crate::model::{Family, ShapeTerm};

/// A parse error at byte `offset` of the string.
#[derive(Debug, Clone, PartialEq)]
pub struct ExprError {
    pub offset: usize,
    pub message: String,
    pub fix: String,
}

fn err(offset: usize, message: impl Into<String>, fix: impl Into<String>) -> ExprError {
    ExprError {
        offset,
        message: message.into(),
        fix: fix.into(),
    }
}

const FIX_FORM: &str = "write a beam function `CF<k>` (clamped-free) or `CP<k>` (clamped-pinned), \
                        k >= 1, or a combination such as `\"CF1 + 0.5*CP1\"`";

/// Parses one entry into its terms (coefficients nonzero, no function twice).
pub fn parse_combo(s: &str) -> Result<Vec<ShapeTerm>, ExprError> {
    let b = s.as_bytes();
    let mut i = 0;
    let skip = |i: &mut usize| {
        while *i < b.len() && b[*i].is_ascii_whitespace() {
            *i += 1;
        }
    };
    let mut terms: Vec<ShapeTerm> = Vec::new();
    skip(&mut i);
    if i == b.len() {
        return Err(err(0, "empty shape function", FIX_FORM));
    }
    while i < b.len() {
        // Sign: optional before the first term, required between terms.
        let mut sign = 1.0;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            if b[i] == b'-' {
                sign = -1.0;
            }
            i += 1;
            skip(&mut i);
        } else if !terms.is_empty() {
            return Err(err(i, "expected `+` or `-` between terms", FIX_FORM));
        }
        if i == b.len() {
            return Err(err(i, "a term is missing after the sign", FIX_FORM));
        }
        // Coefficient.
        let mut coef = 1.0;
        if b[i].is_ascii_digit() || b[i] == b'.' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                let mut j = i + 1;
                if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                    j += 1;
                }
                if j < b.len() && b[j].is_ascii_digit() {
                    while j < b.len() && b[j].is_ascii_digit() {
                        j += 1;
                    }
                    i = j;
                }
            }
            coef = s[start..i].parse::<f64>().map_err(|_| {
                err(
                    start,
                    format!("`{}` is not a number", &s[start..i]),
                    "write the coefficient as e.g. `0.5`",
                )
            })?;
            if !coef.is_finite() {
                return Err(err(
                    start,
                    "the coefficient is not finite",
                    "use a finite coefficient",
                ));
            }
            if coef == 0.0 {
                return Err(err(
                    start,
                    "a coefficient is zero",
                    "drop the term, or give it a nonzero coefficient",
                ));
            }
            skip(&mut i);
            if i < b.len() && b[i] == b'*' {
                i += 1;
                skip(&mut i);
            }
        }
        // Function name.
        let start = i;
        while i < b.len() && b[i].is_ascii_alphabetic() {
            i += 1;
        }
        let letters = &s[start..i];
        let family = match letters {
            "CF" => Family::ClampedFree,
            "CP" => Family::ClampedPinned,
            "" => {
                let found = s[start..]
                    .chars()
                    .next()
                    .map_or("the end".to_string(), |c| format!("`{c}`"));
                return Err(err(
                    start,
                    format!("expected a beam function (`CF<k>` or `CP<k>`), found {found}"),
                    FIX_FORM,
                ));
            }
            other => {
                let hint = match other.to_ascii_uppercase().as_str() {
                    "CF" | "CP" => format!("write `{}` in capitals", other.to_ascii_uppercase()),
                    _ => FIX_FORM.to_string(),
                };
                return Err(err(start, format!("unknown beam function family `{other}`; the families are `CF` (clamped-free) and `CP` (clamped-pinned)"), hint));
            }
        };
        let dstart = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if dstart == i {
            return Err(err(
                dstart,
                format!("`{letters}` needs a mode number, e.g. `{letters}1`"),
                FIX_FORM,
            ));
        }
        let index: usize = match s[dstart..i].parse() {
            Ok(k) if k >= 1 => k,
            _ => {
                return Err(err(
                    dstart,
                    format!("mode number `{}` must be at least 1", &s[dstart..i]),
                    format!("write e.g. `{letters}1` for the first mode"),
                ));
            }
        };
        if terms.iter().any(|t| t.family == family && t.index == index) {
            return Err(err(
                start,
                format!("`{letters}{index}` appears twice in this combination"),
                "combine the two terms into one",
            ));
        }
        terms.push(ShapeTerm {
            coef: sign * coef,
            family,
            index,
        });
        skip(&mut i);
    }
    Ok(terms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_single_and_combinations() {
        let t = parse_combo("CF1").unwrap();
        assert_eq!(
            t,
            vec![ShapeTerm {
                coef: 1.0,
                family: Family::ClampedFree,
                index: 1
            }]
        );
        let t = parse_combo(" 0.8*CF2 - CP1 ").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].coef, 0.8);
        assert_eq!(
            (t[1].coef, t[1].family, t[1].index),
            (-1.0, Family::ClampedPinned, 1)
        );
        let t = parse_combo("-CF10 + 1e-1 CP3").unwrap();
        assert_eq!((t[0].coef, t[0].index, t[1].coef), (-1.0, 10, 0.1));
    }

    #[test]
    fn errors_point_into_the_string() {
        assert_eq!(parse_combo("CX1").unwrap_err().offset, 0);
        assert_eq!(parse_combo("CF1 + 0.5*CQ2").unwrap_err().offset, 10);
        assert_eq!(parse_combo("CF1 CP1").unwrap_err().offset, 4);
        assert_eq!(parse_combo("CF0").unwrap_err().offset, 2);
        assert_eq!(parse_combo("CF").unwrap_err().offset, 2);
        assert_eq!(parse_combo("").unwrap_err().offset, 0);
        assert_eq!(parse_combo("CF1 +").unwrap_err().offset, 5);
        assert_eq!(parse_combo("CF1 + CF1").unwrap_err().offset, 6);
        assert_eq!(parse_combo("0*CF1").unwrap_err().offset, 0);
        assert!(parse_combo("cf1").unwrap_err().fix.contains("capitals"));
        assert!(parse_combo("CF99999999999999999999999").is_err());
    }
}
