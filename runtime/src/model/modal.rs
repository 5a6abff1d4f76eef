//! A flexible body described by finite-element data (`kind = "modal"`): lumped nodes and the
//! modes of the body clamped at its body-axes origin, read from a JSON file.
//!
//! The layout of the file (SI units, positions in body axes):
//!
//! ```text
//! { "nodes": [{"name": .., "position": [x, y, z], "mass": m, "inertia": [[..], [..], [..]]}, ..],
//!   "modes": [{"frequency": rad/s, "damping": ratio,
//!              "translation": [[ux, uy, uz] per node], "rotation": [[rx, ry, rz] per node]}, ..] }
//! ```
//!
//! `inertia` (a node's own rotary inertia about itself) and `damping` are optional. The modes
//! may come in any scaling; each is rescaled here so that its largest nodal translation is 1,
//! which makes the elastic coordinate the largest displacement it causes (m).

use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Relative tolerance on the mass orthogonality of the modes, `|v_i^T M v_j| <= tol sqrt(mu_i
/// mu_j)`: FE solvers give them to round-off; a file whose modes are not orthogonal was written
/// with another mass matrix than its nodes'.
pub const ORTHOGONALITY_TOL: f64 = 1e-6;

/// One lumped node.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub name: String,
    /// Position in body axes (m).
    pub position: Vector3<f64>,
    /// Mass (kg), positive.
    pub mass: f64,
    /// Rotary inertia about the node (kg m^2); zero when the file gives none.
    pub inertia: Matrix3<f64>,
}

/// One mode of the body clamped at its origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Circular frequency (rad/s).
    pub frequency: f64,
    /// Damping ratio (of critical).
    pub damping: f64,
    /// Translation of every node (body axes), scaled to a largest norm of 1.
    pub translation: Vec<Vector3<f64>>,
    /// Rotation of every node (rad per unit of the coordinate).
    pub rotation: Vec<Vector3<f64>>,
}

/// A modal body: its nodes, the modes it keeps (`modes = k`: the first k) and its tip node.
#[derive(Debug, Clone, PartialEq)]
pub struct Modal {
    /// The JSON file, as the model file names it resolved against the model file's folder.
    pub file: PathBuf,
    pub nodes: Vec<Node>,
    pub modes: Vec<Mode>,
    /// The node `<body>.tip.*` reports: `tip_node`, by default the node farthest from the origin.
    pub tip: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    nodes: Vec<RawNode>,
    modes: Vec<RawMode>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNode {
    name: String,
    position: [f64; 3],
    mass: f64,
    inertia: Option<[[f64; 3]; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMode {
    frequency: f64,
    #[serde(default)]
    damping: f64,
    translation: Vec<[f64; 3]>,
    rotation: Vec<[f64; 3]>,
}

/// A refusal of a modal file: what is wrong (naming the file and the place in it) and the fix.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalError {
    pub message: String,
    pub fix: String,
}

fn refuse(file: &Path, what: String, fix: &str) -> ModalError {
    ModalError {
        message: format!("{}: {what}", file.display()),
        fix: fix.to_string(),
    }
}

impl Modal {
    /// Reads and checks `file`: positive masses, one translation and rotation per node in every
    /// mode, finite numbers, positive frequencies, mass-orthogonal modes; keeps the first `keep`
    /// modes (all when `None`) and the tip node `tip` (by name).
    pub fn load(file: &Path, keep: Option<usize>, tip: Option<&str>) -> Result<Modal, ModalError> {
        let text = std::fs::read_to_string(file).map_err(|e| {
            refuse(
                file,
                format!("cannot be read ({e})"),
                "give `file` as a path relative to the model file",
            )
        })?;
        let raw: RawFile = serde_json::from_str(&text).map_err(|e| {
            refuse(
                file,
                format!("line {}, column {}: {e}", e.line(), e.column()),
                "write the layout of docs/model-format.md, \"Modal bodies\"",
            )
        })?;
        let n = raw.nodes.len();
        if n == 0 {
            return Err(refuse(file, "has no nodes".into(), "list the body's nodes"));
        }
        let mut nodes = Vec::with_capacity(n);
        for (i, rn) in raw.nodes.iter().enumerate() {
            let at = format!("node {i} (`{}`)", rn.name);
            if !(rn.mass.is_finite() && rn.mass > 0.0) {
                return Err(refuse(
                    file,
                    format!("{at}: the mass must be positive, got {}", rn.mass),
                    "give every node a positive mass (kg)",
                ));
            }
            if nodes.iter().any(|m: &Node| m.name == rn.name) {
                return Err(refuse(
                    file,
                    format!("{at}: a second node of that name"),
                    "give every node its own name",
                ));
            }
            let position = Vector3::from(rn.position);
            let inertia = rn
                .inertia
                .map_or(Matrix3::zeros(), |j| Matrix3::from_fn(|r, c| j[r][c]));
            if !position.iter().chain(inertia.iter()).all(|v| v.is_finite()) {
                return Err(refuse(
                    file,
                    format!("{at}: a number that is not finite"),
                    "give finite positions (m) and inertias (kg m^2)",
                ));
            }
            let size = inertia.norm();
            let asymmetric = (inertia - inertia.transpose()).norm() > 1e-12 * size;
            if asymmetric || inertia.symmetric_eigenvalues().min() < -1e-12 * size {
                return Err(refuse(
                    file,
                    format!("{at}: the inertia is not symmetric positive semi-definite"),
                    "give the node's rotary inertia tensor about the node (kg m^2), or leave it out",
                ));
            }
            nodes.push(Node {
                name: rn.name.clone(),
                position,
                mass: rn.mass,
                inertia,
            });
        }
        let available = raw.modes.len();
        let keep = keep.unwrap_or(available);
        if keep == 0 || keep > available {
            return Err(refuse(
                file,
                format!("has {available} modes, but the body keeps {keep}"),
                "set `modes` between 1 and the number of modes in the file",
            ));
        }
        let mut modes = Vec::with_capacity(keep);
        for (k, rm) in raw.modes.iter().take(keep).enumerate() {
            let at = format!("mode {k}");
            for (what, len) in [
                ("translation", rm.translation.len()),
                ("rotation", rm.rotation.len()),
            ] {
                if len != n {
                    return Err(refuse(
                        file,
                        format!("{at}: `{what}` has {len} entries, but there are {n} nodes"),
                        "give one translation and one rotation per node, in the order of `nodes`",
                    ));
                }
            }
            if !(rm.frequency.is_finite() && rm.frequency > 0.0) {
                return Err(refuse(
                    file,
                    format!("{at}: the frequency must be positive, got {}", rm.frequency),
                    "give the mode's circular frequency in rad/s",
                ));
            }
            if !(rm.damping.is_finite() && rm.damping >= 0.0) {
                return Err(refuse(
                    file,
                    format!(
                        "{at}: the damping ratio must be finite and not negative, got {}",
                        rm.damping
                    ),
                    "give the damping as a fraction of critical, e.g. 0.005",
                ));
            }
            let translation: Vec<Vector3<f64>> =
                rm.translation.iter().map(|&t| Vector3::from(t)).collect();
            let rotation: Vec<Vector3<f64>> =
                rm.rotation.iter().map(|&r| Vector3::from(r)).collect();
            if !translation
                .iter()
                .chain(&rotation)
                .all(|v| v.iter().all(|x| x.is_finite()))
            {
                return Err(refuse(
                    file,
                    format!("{at}: a number that is not finite"),
                    "give finite mode shapes",
                ));
            }
            let scale = translation.iter().map(|t| t.norm()).fold(0.0, f64::max);
            if scale == 0.0 {
                return Err(refuse(
                    file,
                    format!("{at}: moves no node"),
                    "give the mode's nodal translations",
                ));
            }
            modes.push(Mode {
                frequency: rm.frequency,
                damping: rm.damping,
                translation: translation.iter().map(|t| t / scale).collect(),
                rotation: rotation.iter().map(|r| r / scale).collect(),
            });
        }
        let body = Modal {
            file: file.to_path_buf(),
            nodes,
            modes,
            tip: 0,
        };
        for i in 0..keep {
            for j in 0..i {
                let (mij, mii, mjj) = (
                    body.modal_mass(i, j),
                    body.modal_mass(i, i),
                    body.modal_mass(j, j),
                );
                if mij.abs() > ORTHOGONALITY_TOL * (mii * mjj).sqrt() {
                    return Err(refuse(file, format!("modes {j} and {i} are not mass-orthogonal: v_{j}^T M v_{i} = {mij:.3e}, {:.1e} of their modal masses", mij.abs() / (mii * mjj).sqrt()), "give the modes of the same mass matrix as the nodes' masses (a lumped-mass eigenanalysis)"));
                }
            }
        }
        let tip = match tip {
            Some(name) => body.node(name).ok_or_else(|| {
                refuse(
                    file,
                    format!("has no node named `{name}` (`tip_node`)"),
                    "name one of the file's nodes",
                )
            })?,
            None => (0..body.nodes.len())
                .max_by(|&a, &b| {
                    body.nodes[a]
                        .position
                        .norm()
                        .total_cmp(&body.nodes[b].position.norm())
                })
                .unwrap_or(0),
        };
        Ok(Modal { tip, ..body })
    }

    /// The index of the node named `name`.
    pub fn node(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name == name)
    }

    /// The index of the node at `point` (body axes), exactly where the file puts it.
    pub fn node_at(&self, point: &Vector3<f64>) -> Option<usize> {
        self.nodes.iter().position(|n| n.position == *point)
    }

    /// Number of elastic coordinates, one per mode kept.
    pub fn n_q(&self) -> usize {
        self.modes.len()
    }

    /// `v_i^T M v_j` of the lumped masses and rotary inertias (kg).
    pub fn modal_mass(&self, i: usize, j: usize) -> f64 {
        let (a, b) = (&self.modes[i], &self.modes[j]);
        (self.nodes.iter().enumerate())
            .map(|(n, node)| {
                node.mass * a.translation[n].dot(&b.translation[n])
                    + a.rotation[n].dot(&(node.inertia * b.rotation[n]))
            })
            .sum()
    }

    /// The largest distance of a node from the origin (m): the body's size.
    pub fn size(&self) -> f64 {
        self.nodes
            .iter()
            .map(|n| n.position.norm())
            .fold(0.0, f64::max)
    }
}
