//! Model file text -> validated [`Model`]: parsing (serde, [`super::file`]), checks, resolution.
//!
//! The checks, in the order they run (the first failure is reported):
//! 1. TOML syntax, then the shape of every table (unknown keys, wrong types) via serde;
//! 2. `[simulation]`;
//! 3. names: well-formed, unique across bodies, torquers and actuators;
//! 4. each body's own data (beam or rigid, eqs. 83 and 88 need `A`, `I`, `rho`, `E`, the functions);
//! 5. the tree: parents exist, exactly one root, no cycle; bodies put in DFS pre-order;
//! 6. hinges (`L_pq`, eq. 42a) and initial states;
//! 7. torquers, actuators (eq. 26) and control (eq. 87).
//!
//! Every error is a [`ModelError::Invalid`] pointing at the offending value.

mod prescribed;
mod shape_expr;

use super::error::{line_column, ErrorKind};
use super::file::*;
use super::*;
use nalgebra::DMatrix;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::ops::Range;
use std::path::Path;

type Result<T> = std::result::Result<T, ModelError>;

/// Resolves a `body = "..."` key (who is asking, the key, the table's span) to a tree index.
type FindBody<'a> = dyn Fn(&str, &Option<S<String>>, Range<usize>) -> Result<usize> + 'a;

/// Tolerance on a point lying inside a beam's xi range.
const XI_TOL: f64 = 1e-12;

/// Tolerance on `xi_r - xi_l = 1`.
const XI_LENGTH_TOL: f64 = 1e-9;
/// Relative tolerance on the symmetry of an inertia tensor.
const SYMMETRY_TOL: f64 = 1e-12;

/// Parses and validates model text; `path` is used in messages and for the default name.
pub fn parse_and_validate(text: &str, path: &Path) -> Result<Model> {
    let cx = Cx { text, path };
    let raw = cx.parse()?;
    cx.model(&raw)
}

/// The text being read, for turning spans into positions.
struct Cx<'a> {
    text: &'a str,
    path: &'a Path,
}

/// A body's data checked on its own, before the tree is known.
struct Checked<'r> {
    raw: &'r S<RawBody>,
    name: String,
    kind: BodyKind,
}

impl<'a> Cx<'a> {
    fn at(
        &self,
        kind: ErrorKind,
        span: Range<usize>,
        message: impl Into<String>,
        fix: impl Into<String>,
    ) -> ModelError {
        let (line, column) = line_column(self.text, span.start);
        ModelError::Invalid {
            kind,
            file: self.path.to_path_buf(),
            line,
            column,
            message: message.into(),
            fix: fix.into(),
        }
    }

    // ----------------------------------------------------------------------------------------
    // Parsing

    fn parse(&self) -> Result<RawModel> {
        // NOTE: parsing into a plain table first separates TOML syntax errors from schema errors,
        // which need different fixes; the cost is a second parse of a small file.
        if let Err(e) = toml::from_str::<toml::Table>(self.text) {
            return Err(self.toml_error(&e, true));
        }
        toml::from_str::<RawModel>(self.text).map_err(|e| self.toml_error(&e, false))
    }

    /// Turns a toml/serde error into a positioned error with a fix derived from its kind.
    fn toml_error(&self, e: &toml::de::Error, syntax: bool) -> ModelError {
        let span = e.span().unwrap_or(0..0);
        let msg = e.message().trim().replace('\n', "; ");
        if syntax {
            let msg = match self.text.get(span.clone()) {
                Some(key) if msg == "duplicate key" && !key.is_empty() => {
                    format!("duplicate key `{key}`")
                }
                _ => msg,
            };
            let fix = if msg.contains("duplicate key") {
                "remove or rename one of the two definitions of this key".to_string()
            } else if let Some((_, expected)) = msg.split_once(", expected ") {
                format!("the TOML parser expected {expected} here; correct the syntax (https://toml.io)")
            } else {
                "correct the TOML syntax here (https://toml.io)".to_string()
            };
            return self.at(
                ErrorKind::Syntax,
                span,
                format!("TOML syntax error: {msg}"),
                fix,
            );
        }
        let prefix = enclosing_table(self.text, span.start)
            .map(|t| format!("{t}: "))
            .unwrap_or_default();
        // A single table written as an array of tables (`[[control]]` for `[control]`): serde
        // reports what it then met inside ("wanted exactly 1 element", or an enum variant named
        // after the first key), not this.
        for single in [
            "simulation",
            "control",
            "control.lqr",
            "control.observer",
            "maneuver",
        ] {
            if prefix.starts_with(&format!("`[[{single}]]`")) {
                return self.at(
                    ErrorKind::Type,
                    span,
                    format!(
                        "`[[{single}]]`: `[{single}]` is a single table, not an array of tables"
                    ),
                    format!("write it with single brackets, once: `[{single}]`"),
                );
            }
        }
        let ticked = backticked(&msg);
        if msg.starts_with("missing field") {
            let field = ticked.first().cloned().unwrap_or_default();
            return self.at(
                ErrorKind::Missing,
                span,
                format!("{prefix}missing `{field}`"),
                hint(&field),
            );
        }
        if msg.starts_with("unknown field") && !ticked.is_empty() {
            let key = &ticked[0];
            let allowed = &ticked[1..];
            let list = allowed
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", ");
            let fix = match closest(key, allowed) {
                Some(c) => format!("rename `{key}` to `{c}`, or remove it"),
                None => format!("remove `{key}`, or use one of the allowed keys"),
            };
            let message = if allowed.is_empty() {
                format!("{prefix}unknown key `{key}`; this table takes no keys")
            } else {
                format!("{prefix}unknown key `{key}`; allowed here: {list}")
            };
            return self.at(ErrorKind::Unknown, span, message, fix);
        }
        if msg.starts_with("unknown variant") && !ticked.is_empty() {
            let got = &ticked[0];
            let allowed = &ticked[1..];
            let list = allowed
                .iter()
                .map(|k| format!("\"{k}\""))
                .collect::<Vec<_>>()
                .join(", ");
            let key = key_before(self.text, span.start)
                .map(|k| format!("`{k}` "))
                .unwrap_or_default();
            // The names other tools give the integrators (MATLAB's ode45 and the RK45 of most
            // texts are Dormand-Prince 5(4): "rk4" is one letter away but another method).
            let synonym = match got.to_ascii_lowercase().as_str() {
                "rk45" | "ode45" | "dopri5" | "dopri" | "dormand_prince" => Some("dp45"),
                "dopri853" | "dop8" | "rk8" => Some("dop853"),
                "bdf2" | "tr_bdf2" | "tr-bdf2" => Some("trbdf2"),
                "esdirk" => Some("esdirk4"),
                "etd" | "etdrk" | "exponential" => Some("etdrk4"),
                _ => None,
            }
            .filter(|s| allowed.iter().any(|a| a == s));
            let fix = match (synonym, closest(got, allowed).map(String::as_str)) {
                (Some(c), _) | (None, Some(c)) => format!("write \"{c}\""),
                (None, None) => format!("write one of {list}"),
            };
            return self.at(
                ErrorKind::Type,
                span,
                format!("{prefix}{key}must be one of {list}, got \"{got}\""),
                fix,
            );
        }
        if let Some(rest) = msg.strip_prefix("invalid type: ") {
            let (got, expected) = rest
                .split_once(", expected ")
                .unwrap_or((rest, "another type"));
            let key = key_before(self.text, span.start);
            let k = key.clone().unwrap_or_else(|| "key".to_string());
            // (what the value must be, what to do, an example of the type). A key with its own
            // hint gives its example instead (the type's may be wrong for the key:
            // `direction = [0.0, 1.0]` is not a direction, `rtol = 10.0` no tolerance).
            let (want, todo, example) = if expected.contains("f64") || expected.contains("float") {
                (
                    "a number",
                    "write a number without quotes".to_string(),
                    format!("`{k} = 10.0`"),
                )
            } else if ["i64", "u64", "i32", "u32", "usize", "integer"]
                .iter()
                .any(|t| expected.contains(t))
            {
                (
                    "a whole number",
                    "write a whole number, without quotes or a decimal point".to_string(),
                    format!("`{k} = 4`"),
                )
            } else if expected.contains("string") {
                (
                    "a string",
                    "write a string in double quotes".to_string(),
                    format!("`{k} = \"...\"`"),
                )
            } else if expected.contains("bool") {
                (
                    "true or false",
                    format!("write `{k} = true` or `{k} = false`"),
                    String::new(),
                )
            } else if expected.contains("sequence") {
                if got.starts_with("map") {
                    (
                        "an array of tables",
                        "write each entry as its own `[[...]]` table (two brackets)".to_string(),
                        "`[[body]]`".to_string(),
                    )
                } else {
                    (
                        "a list",
                        "write a list in brackets".to_string(),
                        format!("`{k} = [0.0, 1.0]`"),
                    )
                }
            } else if expected.contains("struct") || expected.contains("map") {
                (
                    "a table",
                    "write a table".to_string(),
                    format!("`{k} = {{ ... }}` or a `[{k}]` section"),
                )
            } else if expected.contains("variant") {
                (
                    "one of the allowed words, in quotes",
                    "see docs/model-format.md for the allowed values".to_string(),
                    String::new(),
                )
            } else {
                (
                    expected,
                    "see docs/model-format.md for the type of this key".to_string(),
                    String::new(),
                )
            };
            let fix = match (
                key.as_deref().and_then(|k| type_hint(&prefix, k)),
                example.is_empty(),
            ) {
                (Some(h), _) => format!("{todo}; {h}"),
                (None, false) => format!("{todo}, e.g. {example}"),
                (None, true) => todo,
            };
            let key = key.map(|k| format!("`{k}` ")).unwrap_or_default();
            return self.at(
                ErrorKind::Type,
                span,
                format!("{prefix}{key}must be {want}, got {got}"),
                fix,
            );
        }
        if msg.starts_with("invalid length") {
            return self.at(
                ErrorKind::Type,
                span,
                format!("{prefix}{msg}"),
                "give the number of elements the message asks for",
            );
        }
        if msg.starts_with("duplicate field") {
            return self.at(
                ErrorKind::Syntax,
                span,
                format!("{prefix}{msg}"),
                "remove one of the two definitions of this key",
            );
        }
        let key = key_before(self.text, span.start);
        if msg.starts_with("wanted string or table") {
            // An enum's value of another type (`integrator = 45`, `kind = 1`).
            let k = key.clone().unwrap_or_else(|| "key".to_string());
            return self.at(
                ErrorKind::Type,
                span,
                format!("{prefix}`{k}` must be one of its allowed words, in double quotes"),
                type_hint(&prefix, &k).unwrap_or_else(|| {
                    format!(
                        "write `{k} = \"...\"` with one of the words docs/model-format.md lists"
                    )
                }),
            );
        }
        self.at(
            ErrorKind::Type,
            span,
            format!("{prefix}{msg}"),
            key.as_deref()
                .and_then(|k| type_hint(&prefix, k))
                .unwrap_or_else(|| "correct this value (see docs/model-format.md)".to_string()),
        )
    }

    // ----------------------------------------------------------------------------------------
    // Small checks

    /// A value no run can honour ([`crate::limits::Refusal`]), at `span` in table `who`.
    fn refused(&self, who: &str, span: Range<usize>, why: crate::limits::Refusal) -> ModelError {
        self.at(
            ErrorKind::Value,
            span,
            format!("{who}: {}", why.what),
            why.fix,
        )
    }

    fn required<'r, T>(
        &self,
        who: &str,
        field: &str,
        v: &'r Option<S<T>>,
        table: Range<usize>,
    ) -> Result<&'r S<T>> {
        v.as_ref().ok_or_else(|| {
            self.at(
                ErrorKind::Missing,
                table,
                format!("{who}: missing `{field}`"),
                hint(field),
            )
        })
    }

    fn finite(&self, who: &str, field: &str, v: &S<f64>) -> Result<f64> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be finite, got {x}"),
                hint(field),
            ))
        }
    }

    fn positive(&self, who: &str, field: &str, v: &S<f64>) -> Result<f64> {
        let x = self.finite(who, field, v)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be positive, got {x}"),
                hint(field),
            ))
        }
    }

    fn non_negative(&self, who: &str, field: &str, v: &S<f64>) -> Result<f64> {
        let x = self.finite(who, field, v)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must not be negative, got {x}"),
                hint(field),
            ))
        }
    }

    fn list(&self, who: &str, field: &str, v: &S<Vec<f64>>, n: usize) -> Result<Vec<f64>> {
        let xs = v.get_ref();
        if xs.len() != n {
            return Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must have {n} elements, got {}", xs.len()),
                hint(field),
            ));
        }
        if let Some(x) = xs.iter().find(|x| !x.is_finite()) {
            return Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be finite, got {x}"),
                hint(field),
            ));
        }
        Ok(xs.clone())
    }

    fn vec3(&self, who: &str, field: &str, v: &S<Vec<f64>>) -> Result<Vector3<f64>> {
        let xs = self.list(who, field, v, 3)?;
        Ok(Vector3::new(xs[0], xs[1], xs[2]))
    }

    /// 1-2-3 angles given as `theta` (rad) or `theta_deg` (deg), at most one of them.
    fn angles(
        &self,
        who: &str,
        theta: &Option<S<Vec<f64>>>,
        theta_deg: &Option<S<Vec<f64>>>,
    ) -> Result<Option<Vector3<f64>>> {
        match (theta, theta_deg) {
            (Some(_), Some(d)) => Err(self.at(
                ErrorKind::Value,
                d.span(),
                format!("{who}: give either `theta` (rad) or `theta_deg` (deg), not both"),
                "remove one of them",
            )),
            (Some(t), None) => Ok(Some(self.vec3(who, "theta", t)?)),
            (None, Some(d)) => Ok(Some(self.vec3(who, "theta_deg", d)? * (PI / 180.0))),
            (None, None) => Ok(None),
        }
    }

    fn unit(&self, who: &str, field: &str, v: &S<Vec<f64>>) -> Result<Vector3<f64>> {
        let x = self.vec3(who, field, v)?;
        let n = x.norm();
        if n > 0.0 && n.is_finite() {
            Ok(x / n)
        } else {
            Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{field}` must be a nonzero vector"),
                hint(field),
            ))
        }
    }

    fn check_name(&self, role: &str, v: &S<String>) -> Result<String> {
        let s = v.get_ref();
        let mut chars = s.chars();
        let ok = chars.next().is_some_and(|c| c.is_ascii_alphabetic())
            && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
        if ok {
            Ok(s.clone())
        } else {
            Err(self.at(
                ErrorKind::Name,
                v.span(),
                format!("{role} name \"{s}\" must start with a letter and contain only letters, digits and `_` (it becomes a CSV column prefix)"),
                hint("name"),
            ))
        }
    }

    // ----------------------------------------------------------------------------------------
    // The model

    fn model(&self, raw: &RawModel) -> Result<Model> {
        let name = match &raw.name {
            Some(n) if n.get_ref().trim().is_empty() => {
                return Err(self.at(ErrorKind::Value, n.span(), "`name` must not be empty", "give the model a name, e.g. `name = \"three_beam\"`, or remove the key to use the file name"));
            }
            Some(n) => n.get_ref().clone(),
            None => self
                .path
                .file_stem()
                .map_or_else(|| "model".to_string(), |s| s.to_string_lossy().into_owned()),
        };
        let simulation = match &raw.simulation {
            Some(s) => self.simulation(s)?,
            None => {
                return Err(self.at(
                    ErrorKind::Missing,
                    0..0,
                    "missing the `[simulation]` table",
                    hint("simulation"),
                ));
            }
        };
        if raw.body.is_empty() {
            return Err(self.at(
                ErrorKind::Missing,
                0..0,
                "the model has no `[[body]]`",
                "add at least one `[[body]]` table (see docs/model-format.md)",
            ));
        }

        // Names, unique across the file.
        let mut seen: HashMap<String, (String, usize)> = HashMap::new();
        let mut name_of = |role: &str,
                           table: &Range<usize>,
                           v: &Option<S<String>>|
         -> Result<String> {
            let v = self.required(&format!("`[[{role}]]`"), "name", v, table.clone())?;
            let n = self.check_name(role, v)?;
            if let Some((r, line)) = seen.get(&n) {
                return Err(self.at(
                    ErrorKind::Name,
                    v.span(),
                    format!("duplicate name `{n}`: the {r} at line {line} already has it; names are unique across bodies, torquers and actuators"),
                    format!("rename this {role}, e.g. `name = \"{n}_2\"`"),
                ));
            }
            seen.insert(
                n.clone(),
                (role.to_string(), line_column(self.text, v.span().start).0),
            );
            Ok(n)
        };
        let body_names = raw
            .body
            .iter()
            .map(|b| name_of("body", &b.span(), &b.get_ref().name))
            .collect::<Result<Vec<_>>>()?;
        let torquer_names = raw
            .torquer
            .iter()
            .map(|t| name_of("torquer", &t.span(), &t.get_ref().name))
            .collect::<Result<Vec<_>>>()?;
        let actuator_names = raw
            .actuator
            .iter()
            .map(|a| name_of("actuator", &a.span(), &a.get_ref().name))
            .collect::<Result<Vec<_>>>()?;

        // Each body on its own.
        let checked = raw
            .body
            .iter()
            .zip(&body_names)
            .map(|(b, n)| {
                Ok(Checked {
                    raw: b,
                    name: n.clone(),
                    kind: self.body_kind(b, &format!("body `{n}`"))?,
                })
            })
            .collect::<Result<Vec<_>>>()?;

        // The tree.
        let parents = self.tree_parents(&checked)?;
        let order = dfs_order(&parents);
        let mut tree_index = vec![0; checked.len()];
        for (t, &d) in order.iter().enumerate() {
            tree_index[d] = t;
        }

        // Hinges and initial states, in declaration order so the first error in the file is reported.
        let mut bodies: Vec<Option<Body>> = (0..checked.len()).map(|_| None).collect();
        for (d, c) in checked.iter().enumerate() {
            let who = format!("body `{}`", c.name);
            let rb = c.raw.get_ref();
            let (hinge, hinge_xi) = match parents[d] {
                None => {
                    for (key, span) in [
                        ("hinge_xi", rb.hinge_xi.as_ref().map(|v| v.span())),
                        ("hinge", rb.hinge.as_ref().map(|v| v.span())),
                    ] {
                        if let Some(span) = span {
                            return Err(self.at(
                                ErrorKind::Value,
                                span,
                                format!("{who} is the root and has no hinge, but gives `{key}`"),
                                format!("remove `{key}`, or give the body a `parent`"),
                            ));
                        }
                    }
                    (Vector3::zeros(), None)
                }
                Some(p) => {
                    let parent = &checked[p];
                    let fix = match parent.kind {
                        BodyKind::Beam(_) => format!("add `hinge_xi = ...` (a point of the beam `{}`) or `hinge = [x, y, z]` (m, in its body axes)", parent.name),
                        BodyKind::Rigid(_) => format!("add `hinge = [x, y, z]` (m, in the body axes of `{}`)", parent.name),
                    };
                    match self.locate(
                        &who,
                        ("hinge_xi", &rb.hinge_xi),
                        ("hinge", &rb.hinge),
                        &parent.kind,
                        &parent.name,
                    )? {
                        Some(loc) => loc,
                        None => {
                            return Err(self.at(
                                ErrorKind::Missing,
                                c.raw.span(),
                                format!("{who} has parent `{}` but no hinge", parent.name),
                                fix,
                            ));
                        }
                    }
                }
            };
            let n_q = match &c.kind {
                BodyKind::Beam(b) => b.n_q(),
                BodyKind::Rigid(_) => 0,
            };
            let initial = self.initial(&who, rb.initial.as_ref(), parents[d].is_none(), n_q)?;
            let fixed = match &rb.fixed {
                Some(f) if *f.get_ref() && parents[d].is_some() => {
                    return Err(self.at(
                        ErrorKind::Value,
                        f.span(),
                        format!("{who}: only the root body can be `fixed` (held at its initial position and attitude); a child moves with its hinge"),
                        "remove `fixed`, or make this body the root",
                    ));
                }
                Some(f) => *f.get_ref(),
                None => false,
            };
            bodies[tree_index[d]] = Some(Body {
                name: c.name.clone(),
                parent: parents[d].map(|p| tree_index[p]),
                hinge,
                hinge_xi,
                kind: c.kind.clone(),
                initial,
                fixed,
                declared_at: d,
            });
        }
        let mut bodies: Vec<Body> = bodies.into_iter().flatten().collect();

        let find_body = |who: &str, v: &Option<S<String>>, table: Range<usize>| -> Result<usize> {
            let v = self.required(who, "body", v, table)?;
            let n = v.get_ref();
            match body_names.iter().position(|b| b == n) {
                Some(d) => Ok(d),
                None => Err(self.at(
                    ErrorKind::Name,
                    v.span(),
                    format!("{who}: there is no body named `{n}`"),
                    name_fix(n, &body_names),
                )),
            }
        };

        let mut torquers = Vec::new();
        for (t, name) in raw.torquer.iter().zip(torquer_names) {
            let who = format!("torquer `{name}`");
            let rt = t.get_ref();
            let d = find_body(&who, &rt.body, t.span())?;
            let (point, _) = self
                .locate(
                    &who,
                    ("at_xi", &rt.at_xi),
                    ("at", &rt.at),
                    &checked[d].kind,
                    &checked[d].name,
                )?
                .unwrap_or((Vector3::zeros(), None));
            let axis = self.unit(
                &who,
                "axis",
                self.required(&who, "axis", &rt.axis, t.span())?,
            )?;
            let profile =
                self.profile(&who, self.required(&who, "profile", &rt.profile, t.span())?)?;
            let max_torque = rt
                .max_torque
                .as_ref()
                .map(|m| self.positive(&who, "max_torque", m))
                .transpose()?;
            torquers.push(Torquer {
                name,
                body: tree_index[d],
                point,
                axis,
                profile,
                max_torque,
            });
        }

        let mut actuators = Vec::new();
        for (a, name) in raw.actuator.iter().zip(actuator_names) {
            let who = format!("actuator `{name}`");
            let ra = a.get_ref();
            let d = find_body(&who, &ra.body, a.span())?;
            let (point, xi) = self
                .locate(
                    &who,
                    ("at_xi", &ra.at_xi),
                    ("at", &ra.at),
                    &checked[d].kind,
                    &checked[d].name,
                )?
                .unwrap_or((Vector3::zeros(), None));
            let direction = self.unit(
                &who,
                "direction",
                self.required(&who, "direction", &ra.direction, a.span())?,
            )?;
            let gain = ra
                .gain
                .as_ref()
                .map(|g| self.non_negative(&who, "gain", g))
                .transpose()?;
            actuators.push(Actuator {
                name,
                body: tree_index[d],
                point,
                xi,
                direction,
                gain,
            });
        }

        let (control, force_limit, lqr) = match &raw.control {
            None => (
                Control {
                    law: ControlLaw::None,
                    gain: 0.0,
                    enabled: true,
                },
                None,
                None,
            ),
            Some(cs) => {
                let c = cs.get_ref();
                let who = "`[control]`";
                let law = match c.law.as_ref().map(|l| *l.get_ref()) {
                    None | Some(RawLaw::None) => ControlLaw::None,
                    Some(RawLaw::DirectVelocityFeedback) => ControlLaw::DirectVelocityFeedback,
                    Some(RawLaw::Lqr) => ControlLaw::Lqr,
                };
                let lqr = self.lqr_weights(law, c, cs.span(), simulation.t_end)?;
                let force_limit = c
                    .force_limit
                    .as_ref()
                    .map(|g| self.positive(who, "force_limit", g))
                    .transpose()?;
                let control = Control {
                    law,
                    gain: c
                        .gain
                        .as_ref()
                        .map(|g| self.non_negative(who, "gain", g))
                        .transpose()?
                        .unwrap_or(0.0),
                    enabled: c.enabled.as_ref().is_none_or(|e| *e.get_ref()),
                };
                (control, force_limit, lqr)
            }
        };

        let prescribed = self.prescribed(raw, &mut bodies)?;
        let maneuver = raw
            .maneuver
            .as_ref()
            .map(|m| {
                self.maneuver(m, &torquers, &|who, v, table| {
                    find_body(who, v, table).map(|d| tree_index[d])
                })
            })
            .transpose()?;

        Ok(Model {
            name,
            source: self.path.to_path_buf(),
            prescribed,
            bodies,
            torquers,
            actuators,
            force_limit,
            lqr,
            control,
            simulation,
            maneuver,
        })
    }

    /// `[maneuver]`: the torquer to design (one with `max_torque`) and the target.
    fn maneuver(
        &self,
        m: &S<RawManeuver>,
        torquers: &[Torquer],
        find_body: &FindBody<'_>,
    ) -> Result<Maneuver> {
        let who = "`[maneuver]`";
        let r = m.get_ref();
        let limited: Vec<usize> = (0..torquers.len())
            .filter(|&i| torquers[i].max_torque.is_some())
            .collect();
        let torquer = match &r.torquer {
            Some(n) => {
                let Some(i) = torquers.iter().position(|t| &t.name == n.get_ref()) else {
                    let names: Vec<String> =
                        torquers.iter().map(|t| format!("`{}`", t.name)).collect();
                    return Err(self.at(
                        ErrorKind::Name,
                        n.span(),
                        format!("{who}: there is no torquer named `{}`", n.get_ref()),
                        format!("name one of the torquers: {}", names.join(", ")),
                    ));
                };
                if torquers[i].max_torque.is_none() {
                    return Err(self.at(
                        ErrorKind::Missing,
                        n.span(),
                        format!(
                            "{who}: torquer `{}` has no `max_torque`, the limit the design needs",
                            torquers[i].name
                        ),
                        format!(
                            "add `max_torque = 100.0` (N m) to the `[[torquer]]` named `{}`",
                            torquers[i].name
                        ),
                    ));
                }
                i
            }
            None => match limited.as_slice() {
                [i] => *i,
                [] => {
                    return Err(self.at(
                        ErrorKind::Missing,
                        m.span(),
                        format!("{who}: no torquer has a `max_torque`, the limit the design needs"),
                        "add `max_torque = 100.0` (N m) to the `[[torquer]]` to design",
                    ))
                }
                _ => {
                    return Err(self.at(
                        ErrorKind::Missing,
                        m.span(),
                        format!(
                            "{who}: {} torquers have a `max_torque`; the design shapes one",
                            limited.len()
                        ),
                        format!(
                            "name it, e.g. `torquer = \"{}\"`",
                            torquers[limited[0]].name
                        ),
                    ))
                }
            },
        };
        let count = |field: &str, v: &S<i64>| -> Result<usize> {
            let x = *v.get_ref();
            if (1..=8).contains(&x) {
                Ok(x as usize)
            } else {
                Err(self.at(
                    ErrorKind::Value,
                    v.span(),
                    format!("{who}: `{field}` must be a whole number from 1 to 8, got {x}"),
                    format!("e.g. `{field} = 2`"),
                ))
            }
        };
        let switches = r
            .switches
            .as_ref()
            .map(|v| count("switches", v))
            .transpose()?;
        let max_switches = r
            .max_switches
            .as_ref()
            .map(|v| count("max_switches", v))
            .transpose()?
            .unwrap_or(4);
        if r.target.is_empty() {
            return Err(self.at(
                ErrorKind::Missing,
                m.span(),
                format!("{who}: no `[[maneuver.target]]`"),
                hint("target"),
            ));
        }
        let mut targets: Vec<ManeuverTarget> = Vec::new();
        for t in &r.target {
            let rt = t.get_ref();
            let who = "`[[maneuver.target]]`";
            let body = find_body(who, &rt.body, t.span())?;
            if targets.iter().any(|x| x.body == body) {
                return Err(self.at(
                    ErrorKind::Name,
                    rt.body.as_ref().map_or(t.span(), |b| b.span()),
                    format!("{who}: a second target for the same body"),
                    "merge the two targets into one",
                ));
            }
            let theta = self.angles(who, &rt.theta, &rt.theta_deg)?;
            let omega = rt
                .omega
                .as_ref()
                .map(|w| self.vec3(who, "omega", w))
                .transpose()?;
            if theta.is_none() && omega.is_none() {
                return Err(self.at(ErrorKind::Missing, t.span(), format!("{who}: the target of this body gives neither `theta_deg` (or `theta`) nor `omega`"), "add `theta_deg = [0.0, 0.0, 41.0]` or `omega = [0.0, 0.0, 0.0]`"));
            }
            targets.push(ManeuverTarget { body, theta, omega });
        }
        Ok(Maneuver {
            torquer,
            targets,
            at_rest: r.at_rest.as_ref().is_none_or(|a| *a.get_ref()),
            switches,
            max_switches,
        })
    }

    /// `[control.lqr]`: required with `law = "lqr"`, refused with another law.
    fn lqr_weights(
        &self,
        law: ControlLaw,
        c: &RawControl,
        control: Range<usize>,
        t_end: f64,
    ) -> Result<Option<LqrWeights>> {
        let who = "`[control.lqr]`";
        let Some(l) = &c.lqr else {
            if let Some(o) = &c.observer {
                return Err(self.at(
                    ErrorKind::Value,
                    o.span(),
                    "`[control.observer]` is given without `[control] law = \"lqr\"` and its \
                     `[control.lqr]` table: the observer's estimate feeds the LQR",
                    "set `law = \"lqr\"` in `[control]` with a `[control.lqr]` table, or remove \
                     the `[control.observer]` table",
                ));
            }
            if law == ControlLaw::Lqr {
                return Err(self.at(
                    ErrorKind::Missing,
                    control,
                    "`[control]`: `law = \"lqr\"` needs its weights in a `[control.lqr]` table",
                    hint("lqr"),
                ));
            }
            return Ok(None);
        };
        if law != ControlLaw::Lqr {
            return Err(self.at(
                ErrorKind::Value,
                l.span(),
                "`[control.lqr]` is given but `[control] law` is not \"lqr\"",
                "set `law = \"lqr\"` in `[control]`, or remove the `[control.lqr]` table",
            ));
        }
        let r = l.get_ref();
        let horizon = r
            .horizon
            .as_ref()
            .map(|h| self.positive(who, "horizon", h))
            .transpose()?;
        if let (Some(h), Some(hs)) = (horizon, &r.horizon) {
            if h > t_end {
                return Err(self.at(
                    ErrorKind::Value,
                    hs.span(),
                    format!("{who}: `horizon` {h} s is after the simulation's `t_end` {t_end} s"),
                    hint("horizon"),
                ));
            }
        }
        let step = r
            .step
            .as_ref()
            .map(|h| self.positive(who, "step", h))
            .transpose()?
            .unwrap_or(0.01);
        if let Some(ss) = &r.step {
            if step > 0.1 * horizon.unwrap_or(t_end) {
                return Err(self.at(
                    ErrorKind::Value,
                    ss.span(),
                    format!("{who}: `step` {step} s leaves fewer than 10 gains over the horizon"),
                    hint("lqr_step"),
                ));
            }
        }
        let tail = r
            .tail
            .as_ref()
            .map(|g| self.non_negative(who, "tail", g))
            .transpose()?
            .unwrap_or(0.0);
        let span = horizon.unwrap_or(t_end) + tail;
        if span / step > crate::limits::MAX_GAINS {
            // At the value that sets the count: the step if given, else the tail, else the table.
            let at = match (&r.step, &r.tail) {
                (Some(s), _) => s.span(),
                (None, Some(t)) => t.span(),
                (None, None) => l.span(),
            };
            return Err(self.refused(who, at, crate::limits::gains_refused(step, span)));
        }
        Ok(Some(LqrWeights {
            q_elastic: self.non_negative(
                who,
                "q_elastic",
                self.required(who, "q_elastic", &r.q_elastic, l.span())?,
            )?,
            q_rate: r
                .q_rate
                .as_ref()
                .map(|g| self.non_negative(who, "q_rate", g))
                .transpose()?
                .unwrap_or(0.0),
            r: self.positive(who, "r", self.required(who, "r", &r.r, l.span())?)?,
            horizon,
            feedforward: r.feedforward.as_ref().is_none_or(|e| *e.get_ref()),
            step,
            weighting: match r.weights.as_ref().map(|w| *w.get_ref()) {
                None | Some(RawLqrWeighting::Diagonal) => LqrWeighting::Diagonal,
                Some(RawLqrWeighting::Energy) => LqrWeighting::Energy,
            },
            tail,
            observer: c.observer.as_ref().map(|o| self.observer(o)).transpose()?,
        }))
    }

    /// `[control.observer]`: positive noise weights and covariance, a finite initial error.
    fn observer(&self, o: &S<RawObserver>) -> Result<ObserverSettings> {
        let who = "`[control.observer]`";
        let r = o.get_ref();
        let pos = |field: &str, v: &Option<S<f64>>, default: f64| -> Result<f64> {
            v.as_ref()
                .map(|g| self.positive(who, field, g))
                .transpose()
                .map(|x| x.unwrap_or(default))
        };
        let d = crate::limits::ObserverWeights::default();
        Ok(ObserverSettings {
            process: pos("process", &r.process, d.process)?,
            velocity_noise: pos("velocity_noise", &r.velocity_noise, d.velocity_noise)?,
            angle_noise: pos("angle_noise", &r.angle_noise, d.angle_noise)?,
            initial: pos("initial", &r.initial, d.initial)?,
            initial_error: r
                .initial_error
                .as_ref()
                .map(|g| self.finite(who, "initial_error", g))
                .transpose()?
                .unwrap_or(0.0),
        })
    }

    fn simulation(&self, s: &S<RawSimulation>) -> Result<Simulation> {
        let who = "`[simulation]`";
        let r = s.get_ref();
        let t_end = self.positive(
            who,
            "t_end",
            self.required(who, "t_end", &r.t_end, s.span())?,
        )?;
        let out = self.required(who, "output_step", &r.output_step, s.span())?;
        let output_step = self.positive(who, "output_step", out)?;
        if output_step > t_end {
            return Err(self.at(
                ErrorKind::Value,
                out.span(),
                format!(
                    "{who}: `output_step` = {output_step} s is longer than `t_end` = {t_end} s"
                ),
                format!("choose an output step of at most {t_end} s"),
            ));
        }
        crate::limits::check_output_points(t_end, output_step, "`t_end`", "`output_step`")
            .map_err(|why| self.refused(who, out.span(), why))?;
        let integrator = match r.integrator.as_ref().map(|i| *i.get_ref()) {
            Some(RawIntegrator::Rk4) => IntegratorKind::Rk4,
            None | Some(RawIntegrator::Dp45) => IntegratorKind::Dp45,
            Some(RawIntegrator::Dop853) => IntegratorKind::Dop853,
            Some(RawIntegrator::TrBdf2) => IntegratorKind::TrBdf2,
            Some(RawIntegrator::Esdirk4) => IntegratorKind::Esdirk4,
            Some(RawIntegrator::Etdrk4) => IntegratorKind::Etdrk4,
        };
        let rtol = r
            .rtol
            .as_ref()
            .map(|v| self.positive(who, "rtol", v))
            .transpose()?
            .unwrap_or(1e-8);
        // A fixed-step method takes no tolerance (a `--integrator` on the command line that does
        // is checked by `integrate`).
        if let (Some(v), false) = (&r.rtol, integrator.is_fixed_step()) {
            if rtol < crate::limits::MIN_RTOL {
                // The file's own fix names the key.
                let why = crate::limits::Refusal {
                    fix: format!("set `rtol` to at least {:e}", crate::limits::MIN_RTOL),
                    ..crate::limits::rtol_too_small(rtol)
                };
                return Err(self.refused(who, v.span(), why));
            }
        }
        let atol = r
            .atol
            .as_ref()
            .map(|v| self.positive(who, "atol", v))
            .transpose()?
            .unwrap_or(rtol * 1e-2);
        let dt =
            r.dt.as_ref()
                .map(|v| self.positive(who, "dt", v))
                .transpose()?
                .unwrap_or(output_step / 10.0);
        if let Some(v) = &r.dt {
            if integrator.is_fixed_step() && t_end / dt > crate::limits::MAX_STEPS as f64 {
                return Err(self.at(
                    ErrorKind::Value,
                    v.span(),
                    format!(
                        "{who}: a fixed step `dt` = {} s over `t_end` = {} s is {:.3e} steps, \
                         more than the integrators' cap of {}",
                        crate::limits::short(dt),
                        crate::limits::short(t_end),
                        t_end / dt,
                        crate::limits::MAX_STEPS
                    ),
                    format!(
                        "set `dt` to at least {:e} s",
                        t_end / crate::limits::MAX_STEPS as f64
                    ),
                ));
            }
        }
        let first_order = match r.first_order.as_ref().map(|i| *i.get_ref()) {
            None | Some(super::file::RawFirstOrder::Paper) => FirstOrderForm::Paper,
            Some(super::file::RawFirstOrder::FreeJoint) => FirstOrderForm::FreeJoint,
        };
        let geometric_stiffening = r
            .geometric_stiffening
            .as_ref()
            .is_some_and(|g| *g.get_ref());
        Ok(Simulation {
            t_end,
            output_step,
            integrator,
            rtol,
            atol,
            dt,
            first_order,
            geometric_stiffening,
        })
    }

    // ----------------------------------------------------------------------------------------
    // Bodies

    fn body_kind(&self, b: &S<RawBody>, who: &str) -> Result<BodyKind> {
        let r = b.get_ref();
        let kind = *self.required(who, "kind", &r.kind, b.span())?.get_ref();
        let beam_keys = [
            ("length", r.length.as_ref().map(|v| v.span())),
            ("diameter", r.diameter.as_ref().map(|v| v.span())),
            ("area", r.area.as_ref().map(|v| v.span())),
            ("iy", r.iy.as_ref().map(|v| v.span())),
            ("iz", r.iz.as_ref().map(|v| v.span())),
            ("density", r.density.as_ref().map(|v| v.span())),
            (
                "youngs_modulus",
                r.youngs_modulus.as_ref().map(|v| v.span()),
            ),
            ("xi", r.xi.as_ref().map(|v| v.span())),
            ("bending", r.bending.as_ref().map(|v| v.span())),
            (
                "shape_functions",
                r.shape_functions.as_ref().map(|v| v.span()),
            ),
            ("halves", r.halves.as_ref().map(|v| v.span())),
        ];
        let rigid_keys = [
            ("mass", r.mass.as_ref().map(|v| v.span())),
            (
                "center_of_mass",
                r.center_of_mass.as_ref().map(|v| v.span()),
            ),
            ("inertia", r.inertia.as_ref().map(|v| v.span())),
            ("inertia_diag", r.inertia_diag.as_ref().map(|v| v.span())),
        ];
        match kind {
            RawKind::Beam => {
                if let Some((key, Some(s))) = rigid_keys.iter().find(|(_, s)| s.is_some()) {
                    return Err(self.at(ErrorKind::Unknown, s.clone(), format!("{who}: `{key}` is a key of rigid bodies, but this body is a beam"), format!("remove `{key}` (a beam's mass and inertia follow from `density`, the section and `length`), or set `kind = \"rigid\"`")));
                }
                Ok(BodyKind::Beam(self.beam(b, who)?))
            }
            RawKind::Rigid => {
                if let Some((key, Some(s))) = beam_keys.iter().find(|(_, s)| s.is_some()) {
                    return Err(self.at(ErrorKind::Unknown, s.clone(), format!("{who}: `{key}` is a key of beams, but this body is rigid"), format!("remove `{key}` (a rigid body takes `mass`, `center_of_mass`, `inertia` or `inertia_diag`), or set `kind = \"beam\"`")));
                }
                Ok(BodyKind::Rigid(self.rigid(b, who)?))
            }
        }
    }

    fn beam(&self, b: &S<RawBody>, who: &str) -> Result<Beam> {
        let r = b.get_ref();
        let table = b.span();
        let length = self.positive(
            who,
            "length",
            self.required(who, "length", &r.length, table.clone())?,
        )?;
        let (diameter, area, iy, iz) = match (&r.diameter, &r.area) {
            (Some(_), Some(a)) => {
                return Err(self.at(ErrorKind::Value, a.span(), format!("{who}: give the cross-section either as `diameter` or as `area`, `iy`, `iz`, not both"), "remove `diameter` or remove `area`, `iy` and `iz`"));
            }
            (Some(d), None) => {
                for (key, v) in [("iy", &r.iy), ("iz", &r.iz)] {
                    if let Some(v) = v {
                        return Err(self.at(ErrorKind::Value, v.span(), format!("{who}: `{key}` goes with `area`; with `diameter` the section is a solid circle, iy = iz = pi d^4/64"), format!("remove `{key}`, or replace `diameter` by `area`, `iy` and `iz`")));
                    }
                }
                let d = self.positive(who, "diameter", d)?;
                let i = PI * d.powi(4) / 64.0;
                (Some(d), PI * d * d / 4.0, i, i)
            }
            (None, Some(a)) => {
                let area = self.positive(who, "area", a)?;
                let iy =
                    self.positive(who, "iy", self.required(who, "iy", &r.iy, table.clone())?)?;
                let iz =
                    self.positive(who, "iz", self.required(who, "iz", &r.iz, table.clone())?)?;
                (None, area, iy, iz)
            }
            (None, None) => {
                return Err(self.at(ErrorKind::Missing, table, format!("{who}: missing the cross-section: `diameter`, or `area` with `iy` and `iz`"), hint("diameter")));
            }
        };
        let density = self.positive(
            who,
            "density",
            self.required(who, "density", &r.density, table.clone())?,
        )?;
        let youngs_modulus = self.positive(
            who,
            "youngs_modulus",
            self.required(who, "youngs_modulus", &r.youngs_modulus, table.clone())?,
        )?;

        let xi = match &r.xi {
            None => [0.0, 1.0],
            Some(v) => {
                let x = self.list(who, "xi", v, 2)?;
                let len = x[1] - x[0];
                if (len - 1.0).abs() > XI_LENGTH_TOL {
                    return Err(self.at(ErrorKind::Value, v.span(), format!("{who}: `xi` = [{}, {}] spans {len}; the range of xi = x/length must span exactly 1", x[0], x[1]), hint("xi")));
                }
                if x[0] > XI_TOL || x[1] < -XI_TOL {
                    return Err(self.at(ErrorKind::Value, v.span(), format!("{who}: `xi` = [{}, {}] does not contain 0: the body-axes origin (the hinge, for a child) must lie on the beam", x[0], x[1]), hint("xi")));
                }
                [x[0], x[1]]
            }
        };

        let bending = match &r.bending {
            None => vec![BendDir::Y],
            Some(v) => {
                if v.get_ref().is_empty() {
                    return Err(self.at(
                        ErrorKind::Value,
                        v.span(),
                        format!("{who}: `bending` is empty"),
                        hint("bending"),
                    ));
                }
                let mut dirs = Vec::new();
                for d in v.get_ref() {
                    let dir = match d.get_ref() {
                        RawBend::Y => BendDir::Y,
                        RawBend::Z => BendDir::Z,
                    };
                    if dirs.contains(&dir) {
                        return Err(self.at(
                            ErrorKind::Value,
                            d.span(),
                            format!("{who}: `bending` lists a direction twice"),
                            "list each of \"y\" and \"z\" at most once",
                        ));
                    }
                    dirs.push(dir);
                }
                dirs
            }
        };

        let functions = match &r.shape_functions {
            None => Vec::new(),
            Some(v) => self.shape_functions(who, v)?,
        };

        let inside = xi[0] < -XI_TOL && xi[1] > XI_TOL;
        let halves = match (&r.halves, inside) {
            (Some(h), true) => match h.get_ref() {
                RawHalves::Antisymmetric => Halves::Antisymmetric,
                RawHalves::Symmetric => Halves::Symmetric,
            },
            (Some(h), false) => {
                return Err(self.at(ErrorKind::Value, h.span(), format!("{who}: `halves` applies only when the body-axes origin is inside the beam; here it is at an end (xi = [{}, {}])", xi[0], xi[1]), "remove `halves`"));
            }
            (None, true) if !functions.is_empty() => {
                return Err(self.at(ErrorKind::Missing, table, format!("{who}: missing `halves`: the body-axes origin is inside the beam (xi = [{}, {}]), so each half needs its own function", xi[0], xi[1]), hint("halves")));
            }
            // NOTE: without shape functions the beam is rigid and how halves would be laid on it
            // does not matter; Antisymmetric is a placeholder.
            (None, true) => Halves::Antisymmetric,
            (None, false) => Halves::OneSided,
        };

        Ok(Beam {
            length,
            diameter,
            area,
            iy,
            iz,
            density,
            youngs_modulus,
            xi,
            bending,
            shapes: ShapeSet { halves, functions },
        })
    }

    fn shape_functions(&self, who: &str, v: &S<Vec<S<String>>>) -> Result<Vec<ShapeCombo>> {
        let mut out: Vec<ShapeCombo> = Vec::new();
        // Coefficient rows over the distinct beam functions, to check linear independence.
        let mut columns: Vec<(Family, usize)> = Vec::new();
        for s in v.get_ref() {
            let label = s.get_ref();
            let terms = shape_expr::parse_combo(label).map_err(|e| {
                // Point into the string when the file spells it literally (no escapes).
                let span = s.span();
                let literal = self
                    .text
                    .get(span.clone())
                    .is_some_and(|t| t.len() == label.len() + 2 && &t[1..t.len() - 1] == label);
                let at = if literal {
                    span.start + 1 + e.offset
                } else {
                    span.start
                };
                self.at(
                    ErrorKind::Value,
                    at..at,
                    format!("{who}: bad shape function \"{label}\": {}", e.message),
                    e.fix,
                )
            })?;
            let mut sorted = terms.clone();
            sorted.sort_by_key(|t| (t.family as u8, t.index));
            for prev in &out {
                let mut p = prev.terms.clone();
                p.sort_by_key(|t| (t.family as u8, t.index));
                if p == sorted {
                    return Err(self.at(
                        ErrorKind::Value,
                        s.span(),
                        format!(
                            "{who}: shape function \"{label}\" is listed twice (also as \"{}\")",
                            prev.label
                        ),
                        "remove the repeated entry",
                    ));
                }
            }
            for t in &terms {
                if !columns.contains(&(t.family, t.index)) {
                    columns.push((t.family, t.index));
                }
            }
            out.push(ShapeCombo {
                label: label.clone(),
                terms,
            });
            if !independent(&out, &columns) {
                return Err(self.at(ErrorKind::Value, s.span(), format!("{who}: shape function \"{label}\" is a linear combination of the ones before it; the mass matrix would be singular"), "remove it or change its coefficients"));
            }
        }
        Ok(out)
    }

    fn rigid(&self, b: &S<RawBody>, who: &str) -> Result<Rigid> {
        let r = b.get_ref();
        let mass = self.positive(who, "mass", self.required(who, "mass", &r.mass, b.span())?)?;
        let center_of_mass = r
            .center_of_mass
            .as_ref()
            .map(|v| self.vec3(who, "center_of_mass", v))
            .transpose()?
            .unwrap_or_else(Vector3::zeros);
        let (inertia, span) = match (&r.inertia, &r.inertia_diag) {
            (Some(_), Some(d)) => {
                return Err(self.at(
                    ErrorKind::Value,
                    d.span(),
                    format!("{who}: give either `inertia` or `inertia_diag`, not both"),
                    "remove one of them",
                ));
            }
            (None, None) => {
                return Err(self.at(
                    ErrorKind::Missing,
                    b.span(),
                    format!("{who}: missing `inertia` (or `inertia_diag`)"),
                    hint("inertia"),
                ));
            }
            (None, Some(d)) => {
                let x = self.vec3(who, "inertia_diag", d)?;
                (Matrix3::from_diagonal(&x), d.span())
            }
            (Some(m), None) => {
                let rows = m.get_ref();
                if rows.len() != 3
                    || rows.iter().any(|row| row.len() != 3)
                    || rows.iter().flatten().any(|x| !x.is_finite())
                {
                    return Err(self.at(
                        ErrorKind::Value,
                        m.span(),
                        format!("{who}: `inertia` must be a 3x3 matrix of finite numbers"),
                        hint("inertia"),
                    ));
                }
                let i = Matrix3::from_fn(|a, c| rows[a][c]);
                let scale = i.amax();
                let asym = (i - i.transpose()).amax();
                if asym > SYMMETRY_TOL * scale {
                    return Err(self.at(
                        ErrorKind::Value,
                        m.span(),
                        format!(
                            "{who}: `inertia` is not symmetric (largest |I_ij - I_ji| = {asym})"
                        ),
                        "make the matrix symmetric: inertia[i][j] = inertia[j][i]",
                    ));
                }
                ((i + i.transpose()) * 0.5, m.span())
            }
        };
        let mut moments: Vec<f64> = inertia
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .copied()
            .collect();
        moments.sort_by(f64::total_cmp);
        let list = format!("{}, {}, {}", moments[0], moments[1], moments[2]);
        if moments[0] <= 0.0 {
            return Err(self.at(
                ErrorKind::Value,
                span,
                format!(
                    "{who}: the inertia is not positive definite (principal moments {list} kg m^2)"
                ),
                "every principal moment of inertia must be positive",
            ));
        }
        let sum: f64 = moments.iter().sum();
        if moments[2] > moments[0] + moments[1] + SYMMETRY_TOL * sum {
            return Err(self.at(ErrorKind::Value, span, format!("{who}: the principal moments of inertia {list} kg m^2 violate the triangle inequality (the largest exceeds the sum of the others), which no mass distribution can have"), "check the inertia values and their units (kg m^2 about the centre of mass)"));
        }
        Ok(Rigid {
            mass,
            center_of_mass,
            inertia,
        })
    }

    fn initial(
        &self,
        who: &str,
        v: Option<&S<RawInitial>>,
        root: bool,
        n_q: usize,
    ) -> Result<InitialState> {
        let mut s = InitialState {
            theta: Vector3::zeros(),
            omega: Vector3::zeros(),
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            q: Vec::new(),
            p: Vec::new(),
        };
        let Some(v) = v else { return Ok(s) };
        let r = v.get_ref();
        let who = format!("{who}: `initial`");
        if let Some(theta) = self.angles(&who, &r.theta, &r.theta_deg)? {
            s.theta = theta;
        }
        if let Some(w) = &r.omega {
            s.omega = self.vec3(&who, "omega", w)?;
        }
        for (key, val, dst) in [
            ("position", &r.position, &mut s.position),
            ("velocity", &r.velocity, &mut s.velocity),
        ] {
            if let Some(x) = val {
                if !root {
                    return Err(self.at(ErrorKind::Value, x.span(), format!("{who}: `{key}` is given for the root body only; a child's motion follows from its hinge"), format!("remove `{key}`")));
                }
                *dst = self.vec3(&who, key, x)?;
            }
        }
        for (key, val, dst) in [("q", &r.q, &mut s.q), ("p", &r.p, &mut s.p)] {
            if let Some(x) = val {
                if !x.get_ref().is_empty() {
                    if x.get_ref().len() != n_q {
                        return Err(self.at(ErrorKind::Value, x.span(), format!("{who}: `{key}` has {} elements, but the body has {n_q} elastic coordinates (bending directions x shape functions)", x.get_ref().len()), format!("give {n_q} values, or remove `{key}` to start from zero")));
                    }
                    *dst = self.list(&who, key, x, n_q)?;
                }
            }
        }
        Ok(s)
    }

    /// A point of body `target` given as a beam coordinate (`xi_key`) or in body axes (`at_key`);
    /// `None` if neither is given. Points on a beam must lie in its xi range.
    #[allow(clippy::type_complexity)]
    fn locate(
        &self,
        who: &str,
        (xi_key, xi): (&str, &Option<S<f64>>),
        (at_key, at): (&str, &Option<S<Vec<f64>>>),
        target: &BodyKind,
        target_name: &str,
    ) -> Result<Option<(Vector3<f64>, Option<f64>)>> {
        match (xi, at) {
            (Some(_), Some(a)) => Err(self.at(
                ErrorKind::Value,
                a.span(),
                format!("{who}: give either `{xi_key}` or `{at_key}`, not both"),
                "remove one of them",
            )),
            (None, None) => Ok(None),
            (Some(x), None) => {
                let BodyKind::Beam(beam) = target else {
                    return Err(self.at(
                        ErrorKind::Value,
                        x.span(),
                        format!("{who}: `{xi_key}` needs a beam, but `{target_name}` is rigid"),
                        format!("give the point in body axes instead, `{at_key} = [x, y, z]` (m)"),
                    ));
                };
                let v = self.finite(who, xi_key, x)?;
                if v < beam.xi[0] - XI_TOL || v > beam.xi[1] + XI_TOL {
                    return Err(self.at(ErrorKind::Value, x.span(), format!("{who}: `{xi_key} = {v}` lies outside body `{target_name}`, whose xi range is [{}, {}]", beam.xi[0], beam.xi[1]), format!("choose `{xi_key}` between {} and {}", beam.xi[0], beam.xi[1])));
                }
                Ok(Some((Vector3::new(v * beam.length, 0.0, 0.0), Some(v))))
            }
            (None, Some(a)) => {
                let p = self.vec3(who, at_key, a)?;
                if let BodyKind::Beam(beam) = target {
                    let v = p.x / beam.length;
                    if v < beam.xi[0] - XI_TOL || v > beam.xi[1] + XI_TOL {
                        return Err(self.at(ErrorKind::Value, a.span(), format!("{who}: `{at_key}` lies outside body `{target_name}`: x / length = {v}, outside its xi range [{}, {}]", beam.xi[0], beam.xi[1]), format!("choose x between {} and {} m", beam.xi[0] * beam.length, beam.xi[1] * beam.length)));
                    }
                }
                Ok(Some((p, None)))
            }
        }
    }

    /// The parents (declaration indices) after checking the tree: parents exist, no body is its
    /// own ancestor, exactly one root.
    fn tree_parents(&self, bodies: &[Checked]) -> Result<Vec<Option<usize>>> {
        let names: Vec<String> = bodies.iter().map(|b| b.name.clone()).collect();
        let mut parents = Vec::with_capacity(bodies.len());
        for (d, b) in bodies.iter().enumerate() {
            let who = format!("body `{}`", b.name);
            parents.push(match &b.raw.get_ref().parent {
                None => None,
                Some(p) => {
                    let n = p.get_ref();
                    match names.iter().position(|x| x == n) {
                        Some(i) if i == d => {
                            return Err(self.at(ErrorKind::Tree, p.span(), format!("{who} is its own parent"), "name another body as `parent`, or remove `parent` if this is the root"));
                        }
                        Some(i) => Some(i),
                        None => {
                            return Err(self.at(ErrorKind::Name, p.span(), format!("{who}: parent `{n}` is not a body of this model"), name_fix(n, &names)));
                        }
                    }
                }
            });
        }
        let roots: Vec<usize> = (0..bodies.len())
            .filter(|&d| parents[d].is_none())
            .collect();
        if roots.len() > 1 {
            let first = &bodies[roots[0]];
            let line = line_column(self.text, first.raw.span().start).0;
            return Err(self.at(ErrorKind::Tree, bodies[roots[1]].raw.span(), format!("body `{}` has no `parent`, but body `{}` (line {line}) is already the root; a model has exactly one root", bodies[roots[1]].name, first.name), format!("give body `{}` a parent, e.g. `parent = \"{}\"`", bodies[roots[1]].name, first.name)));
        }
        // Bodies not reached from the root hang from a cycle: walk up from the first one.
        let reached = match roots.first() {
            Some(&r) => {
                let mut seen = vec![false; bodies.len()];
                for &d in &dfs_order(&parents) {
                    seen[d] = true;
                }
                seen[r] = true;
                seen
            }
            None => vec![false; bodies.len()],
        };
        if let Some(start) = (0..bodies.len()).find(|&d| !reached[d]) {
            let mut path = vec![start];
            let mut d = start;
            while let Some(p) = parents[d] {
                if let Some(k) = path.iter().position(|&x| x == p) {
                    path.drain(..k);
                    break;
                }
                path.push(p);
                d = p;
            }
            // `path` is now the cycle, child to parent; report it at its first-declared member.
            let first = *path.iter().min().unwrap_or(&start);
            let k = path.iter().position(|&x| x == first).unwrap_or(0);
            path.rotate_left(k);
            let chain = path
                .iter()
                .chain(std::iter::once(&first))
                .map(|&d| format!("`{}`", bodies[d].name))
                .collect::<Vec<_>>()
                .join(" -> ");
            let span = bodies[first]
                .raw
                .get_ref()
                .parent
                .as_ref()
                .map_or(bodies[first].raw.span(), |p| p.span());
            return Err(match roots.first() {
                None => self.at(ErrorKind::Tree, span, format!("no root body: every body has a `parent`, and the parents form a cycle {chain}"), "remove `parent` from the body that should be the root"),
                Some(&r) => self.at(ErrorKind::Tree, span, format!("body `{}`: the parents form a cycle {chain}, not connected to the root `{}`", bodies[first].name, bodies[r].name), format!("give one body of the cycle a parent outside it, e.g. `parent = \"{}\"`", bodies[r].name)),
            });
        }
        Ok(parents)
    }

    /// The times `t` of a table (torque profiles, prescribed rates): at least 2, finite,
    /// strictly increasing; `fix_few` is the fix for too few.
    fn table_times(&self, who: &str, tv: &S<Vec<f64>>, fix_few: &str) -> Result<Vec<f64>> {
        let n = tv.get_ref().len();
        if n < 2 {
            return Err(self.at(
                ErrorKind::Value,
                tv.span(),
                format!("{who}: `t` needs at least 2 points, got {n}"),
                fix_few,
            ));
        }
        let t = self.list(who, "t", tv, n)?;
        if let Some(i) = (1..n).find(|&i| t[i] <= t[i - 1]) {
            return Err(self.at(
                ErrorKind::Value,
                tv.span(),
                format!(
                    "{who}: `t` must be strictly increasing, but t[{}] = {} follows t[{}] = {}",
                    i,
                    t[i],
                    i - 1,
                    t[i - 1]
                ),
                "sort the times and remove repeated ones",
            ));
        }
        Ok(t)
    }

    /// The `value` list of a table with `n` times: one finite value per time.
    fn table_values(&self, who: &str, vv: &S<Vec<f64>>, n: usize, fix: &str) -> Result<Vec<f64>> {
        if vv.get_ref().len() != n {
            return Err(self.at(
                ErrorKind::Value,
                vv.span(),
                format!(
                    "{who}: `value` has {} elements but `t` has {n}",
                    vv.get_ref().len()
                ),
                fix,
            ));
        }
        self.list(who, "value", vv, n)
    }

    fn profile(&self, who: &str, v: &S<RawProfile>) -> Result<Profile> {
        let r = v.get_ref();
        let who = format!("{who}: `profile`");
        let kind = *r
            .kind
            .as_ref()
            .ok_or_else(|| {
                self.at(
                    ErrorKind::Missing,
                    v.span(),
                    format!("{who}: missing `kind`"),
                    "add `kind = \"bang_bang\"`, `\"table\"`, `\"switched\"` or `\"versine_switched\"`",
                )
            })?
            .get_ref();
        // The keys of each kind; a key of another kind is reported at its value.
        let keys = [
            ("amplitude", r.amplitude.as_ref().map(|x| x.span())),
            ("switch", r.switch.as_ref().map(|x| x.span())),
            ("end", r.end.as_ref().map(|x| x.span())),
            ("t", r.t.as_ref().map(|x| x.span())),
            ("value", r.value.as_ref().map(|x| x.span())),
            ("interpolation", r.interpolation.as_ref().map(|x| x.span())),
            ("switches", r.switches.as_ref().map(|x| x.span())),
            ("ramp", r.ramp.as_ref().map(|x| x.span())),
        ];
        let kinds: [(RawProfileKind, &str, &[&str]); 4] = [
            (
                RawProfileKind::BangBang,
                "bang_bang",
                &["amplitude", "switch", "end"],
            ),
            (
                RawProfileKind::Table,
                "table",
                &["t", "value", "interpolation"],
            ),
            (
                RawProfileKind::Switched,
                "switched",
                &["amplitude", "switches", "end"],
            ),
            (
                RawProfileKind::VersineSwitched,
                "versine_switched",
                &["amplitude", "switches", "end", "ramp"],
            ),
        ];
        let this = kinds.iter().find(|k| k.0 == kind).map_or("", |k| k.1);
        let allowed = kinds.iter().find(|k| k.0 == kind).map_or(&[][..], |k| k.2);
        if let Some((key, Some(sp))) = keys
            .iter()
            .find(|(k, sp)| sp.is_some() && !allowed.contains(k))
        {
            let owners: Vec<&str> = kinds
                .iter()
                .filter(|k| k.2.contains(key))
                .map(|k| k.1)
                .collect();
            return Err(self.at(
                ErrorKind::Unknown,
                sp.clone(),
                format!(
                    "{who}: `{key}` is a key of {} profiles, but this profile is {this}",
                    owners.join(" and ")
                ),
                format!("remove `{key}`, or set `kind = \"{}\"`", owners[0]),
            ));
        }
        // `amplitude` and `end`, which every kind but `table` has.
        let amplitude_end = || -> Result<(f64, f64)> {
            let amplitude = self.finite(
                &who,
                "amplitude",
                self.required(&who, "amplitude", &r.amplitude, v.span())?,
            )?;
            let en = self.required(&who, "end", &r.end, v.span())?;
            Ok((amplitude, self.positive(&who, "end", en)?))
        };
        match kind {
            RawProfileKind::BangBang => {
                let (amplitude, end) = amplitude_end()?;
                let sw = self.required(&who, "switch", &r.switch, v.span())?;
                let switch = self.positive(&who, "switch", sw)?;
                if switch >= end {
                    return Err(self.at(
                        ErrorKind::Value,
                        sw.span(),
                        format!("{who}: `switch` = {switch} s must come before `end` = {end} s"),
                        "choose 0 < switch < end, e.g. `switch = 2.0, end = 4.0`",
                    ));
                }
                Ok(Profile::BangBang {
                    amplitude,
                    switch,
                    end,
                })
            }
            RawProfileKind::Table => {
                let tv = self.required(&who, "t", &r.t, v.span())?;
                let t = self.table_times(&who, tv, &hint("t"))?;
                let n = t.len();
                if t[0] < 0.0 {
                    return Err(self.at(
                        ErrorKind::Value,
                        tv.span(),
                        format!(
                            "{who}: `t` starts at {} s, before the run starts (0 s)",
                            t[0]
                        ),
                        "make t[0] >= 0",
                    ));
                }
                let vv = self.required(&who, "value", &r.value, v.span())?;
                let value = self.table_values(&who, vv, n, "give one value per time")?;
                let interpolation = match r.interpolation.as_ref().map(|i| *i.get_ref()) {
                    None | Some(RawInterpolation::Linear) => Interpolation::Linear,
                    Some(RawInterpolation::Hold) => Interpolation::Hold,
                };
                Ok(Profile::Table {
                    t,
                    value,
                    interpolation,
                })
            }
            RawProfileKind::Switched | RawProfileKind::VersineSwitched => {
                let (amplitude, end) = amplitude_end()?;
                let sv = self.required(&who, "switches", &r.switches, v.span())?;
                let switches = self.list(&who, "switches", sv, sv.get_ref().len())?;
                let n = switches.len();
                if let Some(i) = (0..n).find(|&i| {
                    let before = if i == 0 { 0.0 } else { switches[i - 1] };
                    switches[i] <= before || switches[i] >= end
                }) {
                    return Err(self.at(
                        ErrorKind::Value,
                        sv.span(),
                        format!(
                            "{who}: `switches` must increase strictly inside (0, end = {end} s), \
                             but switches[{i}] = {} s",
                            switches[i]
                        ),
                        hint("switches"),
                    ));
                }
                if kind == RawProfileKind::Switched {
                    return Ok(Profile::Switched {
                        amplitude,
                        switches,
                        end,
                    });
                }
                let rv = self.required(&who, "ramp", &r.ramp, v.span())?;
                let ramp = self.positive(&who, "ramp", rv)?;
                let shortest = std::iter::once(0.0)
                    .chain(switches.iter().copied())
                    .chain(std::iter::once(end))
                    .collect::<Vec<_>>()
                    .windows(2)
                    .map(|w| w[1] - w[0])
                    .fold(f64::INFINITY, f64::min);
                if ramp > 0.5 * shortest {
                    return Err(self.at(
                        ErrorKind::Value,
                        rv.span(),
                        format!(
                            "{who}: `ramp` = {ramp} s is longer than half the shortest piece \
                             ({shortest} s), so the rise and fall of a pulse would overlap"
                        ),
                        format!("make `ramp` at most {}", 0.5 * shortest),
                    ));
                }
                Ok(Profile::VersineSwitched {
                    amplitude,
                    switches,
                    end,
                    ramp,
                })
            }
        }
    }
}

/// DFS pre-order (declaration indices) from the first root, children in declaration order.
fn dfs_order(parents: &[Option<usize>]) -> Vec<usize> {
    let Some(root) = parents.iter().position(|p| p.is_none()) else {
        return Vec::new();
    };
    let mut children = vec![Vec::new(); parents.len()];
    for (d, p) in parents.iter().enumerate() {
        if let Some(p) = p {
            children[*p].push(d);
        }
    }
    let mut order = Vec::with_capacity(parents.len());
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        order.push(d);
        stack.extend(children[d].iter().rev());
    }
    order
}

/// Whether the coefficient rows of `functions` over `columns` are linearly independent.
fn independent(functions: &[ShapeCombo], columns: &[(Family, usize)]) -> bool {
    let (n, m) = (functions.len(), columns.len());
    if n > m {
        return false;
    }
    let a = DMatrix::from_fn(n, m, |i, j| {
        functions[i]
            .terms
            .iter()
            .find(|t| (t.family, t.index) == columns[j])
            .map_or(0.0, |t| t.coef)
    });
    let sv = a.singular_values();
    let max = sv.max();
    sv.iter().all(|&s| s > 1e-9 * max)
}

/// The header of the table that contains byte `offset`, e.g. "`[[body]]` #2".
fn enclosing_table(text: &str, offset: usize) -> Option<String> {
    let end = text.get(..offset)?.rfind('\n').map_or(0, |i| i + 1);
    let header = |line: &str| -> Option<(String, bool)> {
        let l = line.split('#').next()?.trim();
        let (inner, array) =
            if let Some(x) = l.strip_prefix("[[").and_then(|x| x.strip_suffix("]]")) {
                (x, true)
            } else {
                (l.strip_prefix('[')?.strip_suffix(']')?, false)
            };
        let inner = inner.trim();
        let ok = inner
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && inner
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.');
        ok.then(|| (inner.to_string(), array))
    };
    // The error may be on the header line itself (a missing key reported at the header).
    let upto = text[end..].find('\n').map_or(text.len(), |i| end + i);
    let lines: Vec<&str> = text[..upto].lines().collect();
    let (idx, (name, array)) = lines
        .iter()
        .enumerate()
        .rev()
        .find_map(|(i, l)| header(l).map(|h| (i, h)))?;
    if array {
        let count = lines[..=idx]
            .iter()
            .filter(|l| header(l).is_some_and(|(n, a)| a && n == name))
            .count();
        Some(format!("`[[{name}]]` #{count}"))
    } else {
        Some(format!("`[{name}]`"))
    }
}

/// The key of the `key = value` whose value starts at `offset`, if it is on the same line.
fn key_before(text: &str, offset: usize) -> Option<String> {
    let before = text.get(..offset)?;
    let line = &before[before.rfind('\n').map_or(0, |i| i + 1)..];
    let lhs = line[..line.rfind('=')?].trim_end();
    let key: String = lhs
        .chars()
        .rev()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-')
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    (!key.is_empty()).then_some(key)
}

/// The `backticked` words of a serde message, in order.
fn backticked(msg: &str) -> Vec<String> {
    msg.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// Levenshtein distance, for "did you mean".
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for j in 0..b.len() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != b[j]))
                .min(row[j] + 1)
                .min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// The candidate closest to `word`, if it is close enough to be a typo.
fn closest<'c>(word: &str, candidates: &'c [String]) -> Option<&'c String> {
    candidates
        .iter()
        .map(|c| (distance(word, c), c))
        .filter(|(d, c)| *d <= 2.max(c.len() / 4) && *d < c.len())
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

fn name_fix(name: &str, bodies: &[String]) -> String {
    let list = bodies
        .iter()
        .map(|b| format!("`{b}`"))
        .collect::<Vec<_>>()
        .join(", ");
    match closest(name, bodies) {
        Some(c) => format!("did you mean `{c}`? the bodies are {list}"),
        None => format!("use the name of one of the bodies: {list}"),
    }
}

/// What to write for a key, used as the fix of missing and out-of-range values.
fn hint(field: &str) -> String {
    key_hint(field)
        .unwrap_or_else(|| format!("give `{field}` a valid value (see docs/model-format.md)"))
}

/// [`key_hint`] for a value of the wrong type in the table `prefix` (as [`enclosing_table`]
/// names it): a key of the same name in another table has another meaning (a body's `kind` and
/// a profile's, a body's `initial` state and the observer's covariance, the maneuver's count of
/// `switches` and a profile's times), so those get their hint only in their own table.
fn type_hint(prefix: &str, key: &str) -> Option<String> {
    let own = match key {
        "kind" => prefix.contains("[[body]]") && !prefix.contains('.'),
        "initial" => prefix.contains("[control.observer]"),
        "switches" => !prefix.contains("[maneuver]"),
        _ => true,
    };
    own.then(|| key_hint(key)).flatten()
}

/// [`hint`] for a key that has its own, with an example of the right type; `None` otherwise.
fn key_hint(field: &str) -> Option<String> {
    let h = match field {
        "integrator" => "write the method's name in double quotes, e.g. `integrator = \"dop853\"` (one of \"rk4\", \"dp45\", \"dop853\", \"trbdf2\", \"esdirk4\", \"etdrk4\")",
        "first_order" => "write `first_order = \"paper\"` or `first_order = \"free_joint\"`",
        "law" => "write the law's name in double quotes, e.g. `law = \"direct_velocity_feedback\"` (one of \"none\", \"direct_velocity_feedback\", \"lqr\")",
        "shape_functions" => "list the shape functions as strings, e.g. `shape_functions = [\"CF1\", \"CF2\"]`",
        "weights" => "write `weights = \"diagonal\"` or `weights = \"energy\"`",
        "simulation" => "add a `[simulation]` table, e.g. `[simulation]` with `t_end = 10.0` and `output_step = 0.02`",
        "t_end" => "give the end time in seconds, e.g. `t_end = 10.0`",
        "output_step" => "give the output step in seconds, at most `t_end`, e.g. `output_step = 0.02`",
        "rtol" => "give a positive relative tolerance, e.g. `rtol = 1e-8`",
        "atol" => "give a positive absolute tolerance, e.g. `atol = 1e-10`",
        "dt" => "give the fixed step in seconds, e.g. `dt = 0.002`",
        "name" => "give a name of letters, digits and `_` that starts with a letter, e.g. `name = \"beam1\"`",
        "kind" => "say what the body is: `kind = \"beam\"` or `kind = \"rigid\"`",
        "length" => "give the beam's length in metres, e.g. `length = 10.0`",
        "diameter" => "give the diameter of the solid circular section in metres, e.g. `diameter = 0.032`, or `area`, `iy` and `iz`",
        "area" => "give the cross-section area in m^2, e.g. `area = 8.04e-4`",
        "iy" => "give the second moment of area int z^2 dA in m^4, e.g. `iy = 5.15e-8`",
        "iz" => "give the second moment of area int y^2 dA in m^4, e.g. `iz = 5.15e-8`",
        "density" => "give the density in kg/m^3, e.g. `density = 2700.0`",
        "youngs_modulus" => "give Young's modulus in Pa, e.g. `youngs_modulus = 70e9`",
        "xi" => "give a range of length 1 that contains 0, e.g. `xi = [0.0, 1.0]` (origin at an end) or `xi = [-0.5, 0.5]` (origin in the middle)",
        "bending" => "list the bending directions, e.g. `bending = [\"y\"]` or `bending = [\"y\", \"z\"]`",
        "halves" => "add `halves = \"antisymmetric\"` or `halves = \"symmetric\"`",
        "mass" => "give the mass in kg, e.g. `mass = 10.0`",
        "center_of_mass" => "give the centre of mass in body axes (m), e.g. `center_of_mass = [0.0, 0.0, 0.0]`",
        "inertia" => "give the inertia about the centre of mass in kg m^2, e.g. `inertia_diag = [1.0, 2.0, 2.5]` or `inertia = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.5]]`",
        "inertia_diag" => "give the principal moments in kg m^2, e.g. `inertia_diag = [1.0, 2.0, 2.5]`",
        "hinge" => "give the hinge in the parent's body axes (m), e.g. `hinge = [5.0, 0.0, 0.0]`",
        "hinge_xi" => "give the hinge as a point of the parent beam, e.g. `hinge_xi = 0.5`",
        "theta" => "give three 1-2-3 angles in rad, e.g. `theta = [0.0, 0.0, 3.141592653589793]`",
        "theta_deg" => "give three 1-2-3 angles in degrees, e.g. `theta_deg = [0.0, 0.0, 180.0]`",
        "omega" | "position" | "velocity" | "at" => "give three numbers, e.g. `[0.0, 0.0, 0.0]`",
        "body" => "name the body it acts on, e.g. `body = \"beam1\"`",
        "axis" => "give the torque axis in body axes, e.g. `axis = [0.0, 0.0, 1.0]`",
        "direction" => "give the force direction in body axes, e.g. `direction = [0.0, 1.0, 0.0]`",
        "profile" => "give the torque profile, e.g. `profile = { kind = \"bang_bang\", amplitude = 100.0, switch = 2.0, end = 4.0 }`",
        "amplitude" => "give the amplitude in N m, e.g. `amplitude = 100.0`",
        "switch" => "give the switch time in seconds, e.g. `switch = 2.0`",
        "end" => "give the end time of the torque in seconds, after `switch`, e.g. `end = 4.0`",
        "t" => "give at least two times in seconds, increasing, e.g. `t = [0.0, 1.0, 2.0]`",
        "value" => "give one value per time, e.g. `value = [0.0, 10.0, 0.0]`",
        "gain" => "give a gain in N s/m, zero or more, e.g. `gain = 0.5`",
        "force_limit" => "give the largest actuator force in N, positive, e.g. `force_limit = 2.0`",
        "lqr" => "add a `[control.lqr]` table, e.g. `q_elastic = 1e4` and `r = 1.0`",
        "q_elastic" => "give the weight of the elastic displacements, zero or more, e.g. `q_elastic = 1e4`",
        "q_rate" => "give the weight of the elastic rates, zero or more, e.g. `q_rate = 1e2`",
        "r" => "give the weight of the actuator forces, positive, e.g. `r = 1.0`",
        "horizon" => "give the end of the LQR horizon in seconds, at most `t_end`, e.g. `horizon = 10.0`",
        "process" => "give the observer's process noise intensity, e.g. `process = 1.0`",
        "velocity_noise" => "give a velocity sensor's noise variance in (m/s)^2 s, e.g. `velocity_noise = 1e-4`",
        "angle_noise" => "give an angle sensor's noise variance in rad^2 s, e.g. `angle_noise = 1e-6`",
        "initial" => "give the initial covariance of every state, e.g. `initial = 1e-4`",
        "initial_error" => "give the initial estimate's error on every elastic coordinate in m, e.g. `initial_error = 0.01`",
        "lqr_step" => "give a step of the gain table of at most a tenth of the horizon, e.g. `step = 0.01`",
        "switches" => "give the switch times in seconds, increasing, after 0 and before `end`, e.g. `switches = [1.9, 3.8]`",
        "ramp" => "give the rise time of each pulse in seconds, e.g. `ramp = 0.5`",
        "max_torque" => "give the torquer's limit in N m, e.g. `max_torque = 100.0`",
        "target" => "add a target, e.g. `[[maneuver.target]]` with `body = \"beam1\"` and `theta_deg = [0.0, 0.0, 41.0]`",
        _ => return None,
    };
    Some(h.to_string())
}
