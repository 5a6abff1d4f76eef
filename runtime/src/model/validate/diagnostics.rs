//! Errors that point into the model file: a span turned into a line and column, TOML syntax
//! and schema errors turned into messages with a fix, and the hints and near-miss names that
//! the fixes suggest.

use super::*;

impl Cx<'_> {
    pub(super) fn at(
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

    pub(super) fn parse(&self) -> Result<RawModel> {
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

pub(super) fn name_fix(name: &str, bodies: &[String]) -> String {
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
pub(super) fn hint(field: &str) -> String {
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
        "kind" => "say what the body is: `kind = \"beam\"`, `kind = \"rigid\"` or `kind = \"modal\"` (finite-element data)",
        "length" => "give the beam's length in metres, e.g. `length = 10.0`",
        "section_table" => "give the section along the beam as `section_table = { xi = [0.0, 1.0], rho_A = [2.2, 1.1], EI = [7.2e3, 3.6e3] }` (kg/m, N m^2; `EIy` and `EIz` for a section that bends differently in z and y)",
        "file" => "name the modal body's data file, relative to the model file, e.g. `file = \"panel.json\"` (docs/model-format.md, \"Modal bodies\")",
        "gravity" => "give the gravity field in m/s^2 in inertial axes, e.g. `gravity = [0.0, 0.0, -9.81]`",
        "damping_ratio" => "give the modal damping ratio as a fraction of critical, e.g. `damping_ratio = 0.005` (0.5 %), or a list with one ratio per mode",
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
