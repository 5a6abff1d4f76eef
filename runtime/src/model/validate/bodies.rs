//! Each body's own data: beams (eq. 83, their shape functions eq. 88) and rigid bodies, their
//! initial states, and points on a body (hinges, torquer and actuator points).

use super::*;

/// Tolerance on a point lying inside a beam's xi range.
const XI_TOL: f64 = 1e-12;

/// Tolerance on `xi_r - xi_l = 1`.
const XI_LENGTH_TOL: f64 = 1e-9;
/// Relative tolerance on the symmetry of an inertia tensor.
const SYMMETRY_TOL: f64 = 1e-12;

impl Cx<'_> {
    pub(super) fn body_kind(&self, b: &S<RawBody>, who: &str) -> Result<BodyKind> {
        let r = b.get_ref();
        let kind = *self.required(who, "kind", &r.kind, b.span())?.get_ref();
        let mut beam_keys = vec![("length", r.length.as_ref().map(|v| v.span()))];
        beam_keys.extend(uniform_section_keys(r));
        beam_keys.extend([
            ("xi", r.xi.as_ref().map(|v| v.span())),
            ("bending", r.bending.as_ref().map(|v| v.span())),
            (
                "shape_functions",
                r.shape_functions.as_ref().map(|v| v.span()),
            ),
            ("halves", r.halves.as_ref().map(|v| v.span())),
            ("damping_ratio", r.damping_ratio.as_ref().map(|v| v.span())),
            ("section_table", r.section_table.as_ref().map(|v| v.span())),
        ]);
        let rigid_keys = [
            ("mass", r.mass.as_ref().map(|v| v.span())),
            (
                "center_of_mass",
                r.center_of_mass.as_ref().map(|v| v.span()),
            ),
            ("inertia", r.inertia.as_ref().map(|v| v.span())),
            ("inertia_diag", r.inertia_diag.as_ref().map(|v| v.span())),
        ];
        let modal_keys = [
            ("file", r.file.as_ref().map(|v| v.span())),
            ("modes", r.modes.as_ref().map(|v| v.span())),
            ("tip_node", r.tip_node.as_ref().map(|v| v.span())),
        ];
        let refuse_modal = |what: &str| -> Result<()> {
            match modal_keys.iter().find(|(_, s)| s.is_some()) {
                Some((key, Some(s))) => Err(self.at(
                    ErrorKind::Unknown,
                    s.clone(),
                    format!("{who}: `{key}` is a key of modal bodies, but this body is {what}"),
                    format!("remove `{key}`, or set `kind = \"modal\"`"),
                )),
                _ => Ok(()),
            }
        };
        match kind {
            RawKind::Modal => {
                let other = beam_keys
                    .iter()
                    .chain(&rigid_keys)
                    .find(|(_, s)| s.is_some());
                if let Some((key, Some(s))) = other {
                    return Err(self.at(ErrorKind::Unknown, s.clone(), format!("{who}: `{key}` is not a key of modal bodies, whose mass, stiffness and modes come from their `file`"), format!("remove `{key}`")));
                }
                Ok(BodyKind::Modal(self.modal(b, who)?))
            }
            RawKind::Beam => {
                refuse_modal("a beam")?;
                if let Some((key, Some(s))) = rigid_keys.iter().find(|(_, s)| s.is_some()) {
                    return Err(self.at(ErrorKind::Unknown, s.clone(), format!("{who}: `{key}` is a key of rigid bodies, but this body is a beam"), format!("remove `{key}` (a beam's mass and inertia follow from `density`, the section and `length`), or set `kind = \"rigid\"`")));
                }
                Ok(BodyKind::Beam(self.beam(b, who)?))
            }
            RawKind::Rigid => {
                refuse_modal("rigid")?;
                if let Some((key, Some(s))) = beam_keys.iter().find(|(_, s)| s.is_some()) {
                    return Err(self.at(ErrorKind::Unknown, s.clone(), format!("{who}: `{key}` is a key of beams, but this body is rigid"), format!("remove `{key}` (a rigid body takes `mass`, `center_of_mass`, `inertia` or `inertia_diag`), or set `kind = \"beam\"`")));
                }
                Ok(BodyKind::Rigid(self.rigid(b, who)?))
            }
        }
    }

    /// A modal body: its `file` (relative to the model file's folder), `modes` and `tip_node`,
    /// read and checked by [`Modal::load`].
    fn modal(&self, b: &S<RawBody>, who: &str) -> Result<Modal> {
        let r = b.get_ref();
        let file = self.required(who, "file", &r.file, b.span())?;
        let path = self
            .path
            .parent()
            .unwrap_or(Path::new(""))
            .join(file.get_ref());
        let keep = r.modes.as_ref().map(|m| *m.get_ref());
        let tip = r.tip_node.as_ref().map(|t| t.get_ref().as_str());
        Modal::load(&path, keep, tip).map_err(|e| {
            let span = match (&r.modes, &r.tip_node) {
                (Some(m), _) if e.message.contains("but the body keeps") => m.span(),
                (_, Some(t)) if e.message.contains("`tip_node`") => t.span(),
                _ => file.span(),
            };
            self.at(
                ErrorKind::Value,
                span,
                format!("{who}: {}", e.message),
                e.fix,
            )
        })
    }

    fn beam(&self, b: &S<RawBody>, who: &str) -> Result<Beam> {
        let r = b.get_ref();
        let table = b.span();
        let length = self.positive(
            who,
            "length",
            self.required(who, "length", &r.length, table.clone())?,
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

        let (diameter, area, iy, iz, density, youngs_modulus, section) = match &r.section_table {
            Some(t) => {
                let uniform_keys = uniform_section_keys(r);
                if let Some((key, Some(sp))) = uniform_keys.iter().find(|(_, s)| s.is_some()) {
                    return Err(self.at(ErrorKind::Value, sp.clone(), format!("{who}: `{key}` describes a uniform section, but this beam gives its section in `section_table`"), format!("remove `{key}` (the table's `rho_A` and `EI` hold the section), or remove `section_table`")));
                }
                let t = self.section_table(who, t, xi)?;
                let (rho_a, ei_y, ei_z) = (t.mean(&t.rho_a), t.mean(&t.ei_y), t.mean(&t.ei_z));
                (None, 1.0, ei_y, ei_z, rho_a, 1.0, Some(t))
            }
            None => {
                let required_positive = |key: &str, v: &Option<S<f64>>| {
                    self.positive(who, key, self.required(who, key, v, table.clone())?)
                };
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
                        let iy = required_positive("iy", &r.iy)?;
                        let iz = required_positive("iz", &r.iz)?;
                        (None, area, iy, iz)
                    }
                    (None, None) => {
                        return Err(self.at(ErrorKind::Missing, table, format!("{who}: missing the cross-section: `diameter`, or `area` with `iy` and `iz`"), hint("diameter")));
                    }
                };
                let density = required_positive("density", &r.density)?;
                let youngs_modulus = required_positive("youngs_modulus", &r.youngs_modulus)?;
                (diameter, area, iy, iz, density, youngs_modulus, None)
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

        let n_q = bending.len() * functions.len();
        let damping_ratio = match &r.damping_ratio {
            None => Vec::new(),
            Some(v) => self.damping_ratio(who, v, n_q)?,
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
            damping_ratio,
            table: section,
        })
    }

    /// `section_table`: `xi` strictly increasing from the beam's `xi_l` to its `xi_r`, and as
    /// many positive `rho_A` and `EI` (or `EIy` and `EIz`) values.
    fn section_table(
        &self,
        who: &str,
        t: &S<RawSectionTable>,
        range: [f64; 2],
    ) -> Result<SectionTable> {
        let key = "section_table";
        let r = t.get_ref();
        let xi = self.required(who, "section_table.xi", &r.xi, t.span())?;
        let n = xi.get_ref().len();
        let xs = self.list(who, "section_table.xi", xi, n)?;
        if n < 2 {
            return Err(self.at(
                ErrorKind::Value,
                xi.span(),
                format!("{who}: `{key}.xi` needs at least two rows, got {n}"),
                hint(key),
            ));
        }
        if xs.windows(2).any(|w| w[1] <= w[0]) {
            return Err(self.at(
                ErrorKind::Value,
                xi.span(),
                format!("{who}: `{key}.xi` must increase strictly"),
                hint(key),
            ));
        }
        if (xs[0] - range[0]).abs() > XI_LENGTH_TOL || (xs[n - 1] - range[1]).abs() > XI_LENGTH_TOL
        {
            return Err(self.at(
                ErrorKind::Value,
                xi.span(),
                format!(
                    "{who}: `{key}.xi` runs from {} to {}, but the beam's `xi` range is [{}, {}]",
                    xs[0],
                    xs[n - 1],
                    range[0],
                    range[1]
                ),
                format!(
                    "start the table at xi = {} and end it at xi = {}",
                    range[0], range[1]
                ),
            ));
        }
        let column = |name: &str, v: &Option<S<Vec<f64>>>| -> Result<Vec<f64>> {
            let field = format!("{key}.{name}");
            let v = self.required(who, &field, v, t.span())?;
            let values = self.list(who, &field, v, n)?;
            // A rotary inertia may vanish (a line mass); a mass or a stiffness may not.
            let floor = if name.starts_with("rho_I") {
                -f64::MIN_POSITIVE
            } else {
                0.0
            };
            match values.iter().find(|&&x| x <= floor) {
                Some(x) => Err(self.at(
                    ErrorKind::Value,
                    v.span(),
                    format!("{who}: `{field}` must be positive, got {x}"),
                    hint(key),
                )),
                None => Ok(values),
            }
        };
        let rho_a = column("rho_A", &r.rho_a)?;
        let (ei_y, ei_z) = match (&r.ei, &r.ei_y, &r.ei_z) {
            (Some(_), None, None) => {
                let ei = column("EI", &r.ei)?;
                (ei.clone(), ei)
            }
            (None, Some(_), Some(_)) => (column("EIy", &r.ei_y)?, column("EIz", &r.ei_z)?),
            _ => {
                return Err(self.at(ErrorKind::Value, t.span(), format!("{who}: `{key}` needs the bending stiffness as `EI` (both directions) or as both `EIy` and `EIz`"), hint(key)));
            }
        };
        let (rho_iy, rho_iz) = match (&r.rho_iy, &r.rho_iz) {
            (None, None) => (vec![0.0; n], vec![0.0; n]),
            (Some(_), Some(_)) => (column("rho_Iy", &r.rho_iy)?, column("rho_Iz", &r.rho_iz)?),
            _ => {
                return Err(self.at(
                    ErrorKind::Value,
                    t.span(),
                    format!("{who}: `{key}` gives one of `rho_Iy` and `rho_Iz` without the other"),
                    "give both rotary inertias per length (kg m), or neither",
                ));
            }
        };
        Ok(SectionTable {
            xi: xs,
            rho_a,
            ei_y,
            ei_z,
            rho_iy,
            rho_iz,
        })
    }

    /// `damping_ratio`: one ratio for all `n_q` modes or one per mode, each finite and not
    /// negative; empty when every ratio is zero (an undamped beam).
    fn damping_ratio(&self, who: &str, v: &S<RawRatio>, n_q: usize) -> Result<Vec<f64>> {
        let key = "damping_ratio";
        if n_q == 0 {
            return Err(self.at(ErrorKind::Value, v.span(), format!("{who}: `{key}` damps the beam's modes, but it has no shape functions (it moves as a rigid body)"), "remove `damping_ratio`, or give the beam `shape_functions`"));
        }
        let ratios = match v.get_ref() {
            RawRatio::One(z) => vec![*z; n_q],
            RawRatio::Each(zs) if zs.len() == n_q => zs.clone(),
            RawRatio::Each(zs) => {
                return Err(self.at(ErrorKind::Value, v.span(), format!("{who}: `{key}` lists {} ratios, but the beam has {n_q} modes (bending directions times shape functions)", zs.len()), format!("give one ratio for every mode, e.g. `damping_ratio = 0.01`, or {n_q} of them, for each bending direction, its modes in ascending frequency")));
            }
        };
        if let Some(z) = ratios.iter().find(|z| !(z.is_finite() && **z >= 0.0)) {
            return Err(self.at(
                ErrorKind::Value,
                v.span(),
                format!("{who}: `{key}` must be finite and not negative, got {z}"),
                hint(key),
            ));
        }
        Ok(if ratios.iter().all(|&z| z == 0.0) {
            Vec::new()
        } else {
            ratios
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

    pub(super) fn initial(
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
    pub(super) fn locate(
        &self,
        who: &str,
        (xi_key, xi): (&str, &Option<S<f64>>),
        (at_key, at): (&str, &Option<S<Vec<f64>>>),
        (node_key, node): (&str, &Option<S<String>>),
        target: &BodyKind,
        target_name: &str,
    ) -> Result<Option<(Vector3<f64>, Option<f64>)>> {
        // A modal body's points are its nodes, where its modes are known.
        if let BodyKind::Modal(modal) = target {
            let given = [
                (xi_key, xi.as_ref().map(|v| v.span())),
                (at_key, at.as_ref().map(|v| v.span())),
            ];
            if let Some((key, Some(s))) = given.iter().find(|(_, s)| s.is_some()) {
                return Err(self.at(ErrorKind::Value, s.clone(), format!("{who}: `{key}` is not a point of the modal body `{target_name}`, whose points are its nodes"), format!("name the node: `{node_key} = \"...\"`")));
            }
            let Some(n) = node else { return Ok(None) };
            let names: Vec<String> = modal.nodes.iter().map(|n| n.name.clone()).collect();
            return match modal.node(n.get_ref()) {
                Some(i) => Ok(Some((modal.nodes[i].position, None))),
                None => Err(self.at(
                    ErrorKind::Name,
                    n.span(),
                    format!(
                        "{who}: the modal body `{target_name}` has no node named `{}` (in {})",
                        n.get_ref(),
                        modal.file.display()
                    ),
                    name_fix(n.get_ref(), &names),
                )),
            };
        }
        if let Some(n) = node {
            return Err(self.at(ErrorKind::Value, n.span(), format!("{who}: `{node_key}` names a node of a modal body, but `{target_name}` is not one"), format!("give the point as `{at_key} = [x, y, z]` (m, in its body axes)")));
        }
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
}

/// The keys of a uniform beam's section and material, with the place of each one given.
fn uniform_section_keys(r: &RawBody) -> [(&'static str, Option<Range<usize>>); 6] {
    [
        ("diameter", r.diameter.as_ref().map(|v| v.span())),
        ("area", r.area.as_ref().map(|v| v.span())),
        ("iy", r.iy.as_ref().map(|v| v.span())),
        ("iz", r.iz.as_ref().map(|v| v.span())),
        ("density", r.density.as_ref().map(|v| v.span())),
        (
            "youngs_modulus",
            r.youngs_modulus.as_ref().map(|v| v.span()),
        ),
    ]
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
