//! A model file's numbers edited by path, on its TOML text, so that a sweep or a script names a
//! number as the file writes it. The path is the TOML path with a named table's `name` in place
//! of its array index: `beam2.length` (the `[[body]]` named `beam2`), `maneuver.profile.amplitude`
//! (the `[[torquer]]` named `maneuver`), `control.gain`, `simulation.t_end`; an array entry by its
//! index, `beam3.initial.theta[2]` or `beam3.initial.theta.2`.
//!
//! A first segment that names both a top-level table and a named table is resolved by what the
//! rest of the path reaches; a path that reaches a number in both is refused as ambiguous. The
//! edited text is validated as any model file is (`Model::from_str`), which refuses a key the
//! format does not have.

use toml::Value;

/// The arrays of named tables a path's first segment may name.
const NAMED: [&str; 3] = ["body", "torquer", "actuator"];

/// One segment of a path: a key, or an array index.
#[derive(Debug, Clone, PartialEq)]
enum Segment {
    Key(String),
    Index(usize),
}

/// The segments of `path` (`a.b[2].c` and `a.b.2.c` alike).
fn segments(path: &str) -> Result<Vec<Segment>, String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() && rest.is_empty() {
            return Err(format!("`{path}` has an empty segment"));
        }
        if !key.is_empty() {
            match key.parse::<usize>() {
                Ok(i) if !out.is_empty() => out.push(Segment::Index(i)),
                _ => out.push(Segment::Key(key.to_string())),
            }
        }
        let mut rest = rest;
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .ok_or_else(|| format!("`{path}`: `[` without `]`"))?;
            let i = rest[1..close]
                .parse::<usize>()
                .map_err(|_| format!("`{path}`: `{}` is not an array index", &rest[..=close]))?;
            out.push(Segment::Index(i));
            rest = &rest[close + 1..];
        }
    }
    Ok(out)
}

/// The tables a path's first segment `name` may start from: a top-level table of that key, and
/// every entry of the named arrays whose `name` it is.
fn roots<'a>(doc: &'a Value, name: &str) -> Vec<(String, &'a Value)> {
    let mut out = Vec::new();
    if let Some(v) = doc.get(name).filter(|v| v.is_table()) {
        out.push((format!("the `[{name}]` table"), v));
    }
    for array in NAMED {
        for entry in doc
            .get(array)
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if entry.get("name").and_then(Value::as_str) == Some(name) {
                out.push((format!("the `[[{array}]]` named `{name}`"), entry));
            }
        }
    }
    out
}

/// Root `i` of [`roots`], mutably.
fn root_mut<'a>(doc: &'a mut Value, name: &str, i: usize) -> Option<&'a mut Value> {
    let top = doc.get(name).is_some_and(Value::is_table);
    if top && i == 0 {
        return doc.get_mut(name);
    }
    let is_named = |e: &&mut Value| e.get("name").and_then(Value::as_str) == Some(name);
    let mut k = i - usize::from(top);
    let array = NAMED.iter().find(|a| {
        let n = (doc.get(**a).and_then(Value::as_array).into_iter().flatten())
            .filter(|e| e.get("name").and_then(Value::as_str) == Some(name))
            .count();
        if k < n {
            true
        } else {
            k -= n;
            false
        }
    })?;
    doc.get_mut(*array)?
        .as_array_mut()?
        .iter_mut()
        .filter(is_named)
        .nth(k)
}

/// The value at `rest` below `v`.
fn walk<'a>(mut v: &'a Value, rest: &[Segment]) -> Option<&'a Value> {
    for s in rest {
        v = match s {
            Segment::Key(k) => v.get(k.as_str())?,
            Segment::Index(i) => v.get(*i)?,
        };
    }
    Some(v)
}

/// Where `path` leads in `doc`: the index of the root (into [`roots`]) and the rest of the
/// path, for a number there (or, with `create`, a missing key of an existing table).
fn resolve(doc: &Value, path: &str, create: bool) -> Result<(usize, Vec<Segment>), String> {
    let segs = segments(path)?;
    let Some(Segment::Key(first)) = segs.first() else {
        return Err(format!("`{path}` does not start with a name"));
    };
    let rest = segs[1..].to_vec();
    if rest.is_empty() {
        return Err(format!(
            "`{path}` names a table, not a number: add the key (`{path}.length`, say)"
        ));
    }
    let found = roots(doc, first);
    if found.is_empty() {
        let mut names: Vec<String> = NAMED
            .iter()
            .flat_map(|a| doc.get(*a).and_then(Value::as_array).into_iter().flatten())
            .filter_map(|e| e.get("name").and_then(Value::as_str).map(String::from))
            .collect();
        names.extend(
            (doc.as_table().into_iter().flatten())
                .filter(|(_, v)| v.is_table())
                .map(|(k, _)| k.clone()),
        );
        return Err(format!(
            "`{path}`: no table or named body, torquer or actuator `{first}` (the file has: {})",
            names.join(", ")
        ));
    }
    let number = |v: Option<&Value>| v.is_some_and(|v| v.is_float() || v.is_integer());
    let reach: Vec<usize> = (0..found.len())
        .filter(|&i| {
            number(walk(found[i].1, &rest))
                || (create
                    && walk(found[i].1, &rest).is_none()
                    && matches!(rest.last(), Some(Segment::Key(_)))
                    && walk(found[i].1, &rest[..rest.len() - 1]).is_some_and(Value::is_table))
        })
        .collect();
    match reach.as_slice() {
        [i] => Ok((*i, rest)),
        [] => {
            let what = (found.iter())
                .map(|(w, v)| match walk(v, &rest) {
                    Some(x) if !(x.is_float() || x.is_integer()) => {
                        format!("{w} has `{}` there, which is not a number", x)
                    }
                    Some(_) => unreachable!(),
                    None => format!("{w} has no such key"),
                })
                .collect::<Vec<_>>()
                .join("; ");
            Err(format!("`{path}` is not a number of the file: {what}"))
        }
        _ => Err(format!(
            "`{path}` is ambiguous: {} and {} both have it",
            found[reach[0]].0, found[reach[1]].0
        )),
    }
}

/// The number at `path` in the model text's document `doc`.
pub fn get(doc: &Value, path: &str) -> Result<f64, String> {
    let (i, rest) = resolve(doc, path, false)?;
    let first = match segments(path)?.remove(0) {
        Segment::Key(k) => k,
        Segment::Index(_) => unreachable!(),
    };
    let v = walk(roots(doc, &first)[i].1, &rest).expect("resolved");
    v.as_float()
        .or_else(|| v.as_integer().map(|n| n as f64))
        .ok_or_else(|| format!("`{path}` is not a number"))
}

/// Sets the number at `path` in `doc` to `value` (a key of an existing table the file leaves
/// out is added: the model's validation refuses one the format does not have). An integer of the
/// file stays an integer where `value` is integral.
pub fn set(doc: &mut Value, path: &str, value: f64) -> Result<(), String> {
    if !value.is_finite() {
        return Err(format!("`{path}` = {value}: not a finite number"));
    }
    let (i, rest) = resolve(doc, path, true)?;
    let first = match segments(path)?.remove(0) {
        Segment::Key(k) => k,
        Segment::Index(_) => unreachable!(),
    };
    let root = root_mut(doc, &first, i).expect("resolved");
    let (last, parents) = rest.split_last().expect("a path below the root");
    let mut v = root;
    for s in parents {
        v = match s {
            Segment::Key(k) => v.get_mut(k.as_str()),
            Segment::Index(n) => v.get_mut(*n),
        }
        .expect("resolved");
    }
    let old = match last {
        Segment::Key(k) => v.get(k.as_str()),
        Segment::Index(n) => v.get(*n),
    };
    let new = match old {
        Some(Value::Integer(_)) if value.fract() == 0.0 && value.abs() < 9e15 => {
            Value::Integer(value as i64)
        }
        _ => Value::Float(value),
    };
    match last {
        Segment::Key(k) => {
            v.as_table_mut()
                .ok_or_else(|| format!("`{path}`: not in a table"))?
                .insert(k.clone(), new);
        }
        Segment::Index(n) => *v.get_mut(*n).expect("resolved") = new,
    }
    Ok(())
}

/// Every number of the model text's document `doc` with its path, in the file's order: the
/// named tables' by their names (`beam2.length`), the others by their keys
/// (`simulation.t_end`), array entries by index (`beam1.hinge[0]`). Each path reads back its
/// number with [`get`]; one that does not (a name that two tables share, say) is left out.
pub fn numbers(doc: &Value) -> Vec<(String, f64)> {
    fn leaves(prefix: &str, v: &Value, out: &mut Vec<(String, f64)>) {
        match v {
            Value::Float(x) => out.push((prefix.to_string(), *x)),
            Value::Integer(n) => out.push((prefix.to_string(), *n as f64)),
            Value::Table(t) => {
                for (k, x) in t {
                    leaves(&format!("{prefix}.{k}"), x, out);
                }
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    leaves(&format!("{prefix}[{i}]"), x, out);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    for (key, v) in doc.as_table().into_iter().flatten() {
        match (NAMED.contains(&key.as_str()), v) {
            (true, Value::Array(entries)) => {
                for e in entries {
                    if let Some(name) = e.get("name").and_then(Value::as_str) {
                        leaves(name, e, &mut out);
                    }
                }
            }
            (_, Value::Table(_)) => leaves(key, v, &mut out),
            _ => {}
        }
    }
    out.retain(|(path, x)| get(doc, path).ok() == Some(*x));
    out
}

/// `text` (a model file) with the numbers `edits` set, as TOML text.
pub fn with_numbers(text: &str, edits: &[(&str, f64)]) -> Result<String, String> {
    let mut doc: Value = toml::from_str(text).map_err(|e| format!("the model file: {e}"))?;
    for (path, v) in edits {
        set(&mut doc, path, *v)?;
    }
    toml::to_string(&doc).map_err(|e| format!("cannot write the edited model: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    const THREE_BEAM: &str = include_str!("../../../models/three_beam.toml");

    #[test]
    fn numbers_are_found_by_the_names_of_their_tables() {
        let doc: Value = toml::from_str(THREE_BEAM).unwrap();
        assert_eq!(get(&doc, "beam2.length").unwrap(), 10.0);
        assert_eq!(get(&doc, "simulation.t_end").unwrap(), 10.0);
        assert_eq!(get(&doc, "control.gain").unwrap(), 0.5);
        // The torquer named `maneuver`, not the `[maneuver]` table (which has no `profile`).
        assert_eq!(get(&doc, "maneuver.profile.amplitude").unwrap(), 100.0);
        assert_eq!(
            get(&doc, "beam3.initial.theta[2]").unwrap(),
            std::f64::consts::PI
        );
        assert_eq!(
            get(&doc, "beam3.initial.theta.2").unwrap(),
            std::f64::consts::PI
        );
        assert_eq!(get(&doc, "beam2_tip.at_xi").unwrap(), 1.0);
    }

    #[test]
    fn an_edited_file_is_the_file_with_that_number() {
        let text = with_numbers(
            THREE_BEAM,
            &[("beam2.length", 9.5), ("maneuver.profile.amplitude", 80.0)],
        )
        .unwrap();
        let m = Model::from_str(&text, "edited.toml").unwrap();
        let base = Model::from_str(THREE_BEAM, "three_beam.toml").unwrap();
        let crate::model::BodyKind::Beam(b) = &m.bodies[1].kind else {
            unreachable!()
        };
        assert_eq!(b.length, 9.5);
        assert_eq!(m.torquers[0].profile.value_on_piece(0.5, 0.5), 80.0);
        assert_eq!(base.torquers[0].profile.value_on_piece(0.5, 0.5), 100.0);
        // Everything else is the file's.
        assert_eq!(m.bodies.len(), base.bodies.len());
        assert_eq!(m.actuators.len(), base.actuators.len());
        assert_eq!(m.control.gain, base.control.gain);
    }

    #[test]
    fn a_bad_path_says_what_the_file_has() {
        let doc: Value = toml::from_str(THREE_BEAM).unwrap();
        let e = get(&doc, "beam9.length").unwrap_err();
        assert!(
            e.contains("no table or named body") && e.contains("beam2"),
            "{e}"
        );
        let e = get(&doc, "beam2.name").unwrap_err();
        assert!(e.contains("not a number"), "{e}");
        let e = get(&doc, "beam2").unwrap_err();
        assert!(e.contains("names a table"), "{e}");
        let e = get(&doc, "beam2.lenght").unwrap_err();
        assert!(e.contains("has no such key"), "{e}");
        let mut doc = doc;
        assert!(set(&mut doc, "beam2.length", f64::NAN).is_err());
        // A key the file leaves out is added, and the validation refuses a misspelt one.
        let text = with_numbers(THREE_BEAM, &[("beam2.lenght", 9.0)]).unwrap();
        assert!(Model::from_str(&text, "x.toml").is_err());
    }

    /// Every number the listing finds reads back by its path, and the listing has the numbers a
    /// sweep edits, by the paths the docs give.
    #[test]
    fn every_number_is_listed_by_a_path_that_reads_it_back() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../models/three_beam.toml"
        ))
        .unwrap();
        let doc: Value = toml::from_str(&text).unwrap();
        let all = numbers(&doc);
        for (path, v) in &all {
            assert_eq!(get(&doc, path), Ok(*v), "{path}");
        }
        let has = |p: &str| all.iter().any(|(q, _)| q == p);
        for p in [
            "beam2.length",
            "beam2.density",
            "maneuver.profile.amplitude",
            "simulation.t_end",
            "control.gain",
            "beam2.xi[1]",
            "beam3.initial.theta[2]",
        ] {
            assert!(has(p), "{p} missing from {all:?}");
        }
        assert!(all.len() > 40, "{}", all.len());
    }
}
