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

mod bodies;
mod control;
mod diagnostics;
mod fields;
mod maneuver;
mod prescribed;
mod profile;
mod shape_expr;
mod simulation;
mod tree;

use self::diagnostics::{hint, name_fix};
use self::tree::dfs_order;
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
                        ("hinge_node", rb.hinge_node.as_ref().map(|v| v.span())),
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
                        BodyKind::Modal(_) => format!("add `hinge_node = \"...\"` (a node of `{}`)", parent.name),
                    };
                    match self.locate(
                        &who,
                        ("hinge_xi", &rb.hinge_xi),
                        ("hinge", &rb.hinge),
                        ("hinge_node", &rb.hinge_node),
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
                BodyKind::Modal(m) => m.n_q(),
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
                    ("at_node", &rt.at_node),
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
                    ("at_node", &ra.at_node),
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
            inputs: None,
        })
    }
}
