#!/usr/bin/env python3
"""Writes the modal data of a solar-array panel from scikit-fem, for a `kind = "modal"` body: a
3-D linear-elastic solid (triquadratic 27-node hexahedra, which bend without the shear locking of
trilinear ones), clamped along its root edge (x = 0), masses lumped by row sums of the
consistent mass matrix, its lowest modes by a shift-invert eigensolve, in the JSON layout of
docs/model-format.md ("Modal bodies"). Every point that carries degrees of freedom (vertices,
edge, face and cell midpoints) is a node.

    pip install scikit-fem scipy numpy
    python3 scripts/skfem_panel_modal.py [--length 2.0] [--width 1.0] [--thickness 0.02]
        [--elements 10,6,1] [--modes 6] [--out panel.json]

The body axes: x along the panel from its root edge, y across it, z through its thickness; the
origin (node `hinge`) is the middle of the root edge. Nodal rotations are half the curl of the
displacement, by differences on the grid of the nodes.
"""
import argparse
import json

import numpy as np
from scipy.sparse import diags
from scipy.sparse.linalg import eigsh
from skfem import Basis, BilinearForm, ElementHex2, ElementVector, MeshHex, asm
from skfem.helpers import dot
from skfem.models.elasticity import lame_parameters, linear_elasticity

DENSITY, MODULUS, POISSON = 2700.0, 70e9, 0.33    # aluminium


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=2.0)
    ap.add_argument("--width", type=float, default=1.0)
    ap.add_argument("--thickness", type=float, default=0.02)
    ap.add_argument("--elements", default="10,6,1", help="along x, y, z; y even")
    ap.add_argument("--modes", type=int, default=6)
    ap.add_argument("--damping", type=float, default=0.005)
    ap.add_argument("--out", default="panel.json")
    a = ap.parse_args()
    nx, ny, nz = (int(v) for v in a.elements.split(","))
    xs = np.linspace(0.0, a.length, nx + 1)
    ys = np.linspace(-a.width / 2, a.width / 2, ny + 1)
    zs = np.linspace(-a.thickness / 2, a.thickness / 2, nz + 1)
    mesh = MeshHex.init_tensor(xs, ys, zs)
    basis = Basis(mesh, ElementVector(ElementHex2()))
    k = asm(linear_elasticity(*lame_parameters(MODULUS, POISSON)), basis)

    @BilinearForm
    def mass(u, v, w):
        return DENSITY * dot(u, v)

    m_lumped = np.asarray(asm(mass, basis).sum(axis=1)).ravel()
    clamped = basis.get_dofs(lambda x: np.isclose(x[0], 0.0)).all()
    free = basis.complement_dofs(clamped)
    lam, vecs = eigsh(k[free][:, free], k=a.modes, M=diags(m_lumped[free]), sigma=0.0,
                      which="LM")
    order = np.argsort(lam)
    # Every point with degrees of freedom, its three (one per component) a column.
    dofs = np.hstack([basis.nodal_dofs, basis.edge_dofs, basis.facet_dofs, basis.interior_dofs])
    p = basis.doflocs[:, dofs[0]]
    # The grid index of every point (half the element spacing), for the curl's differences.
    gx, gy, gz = 2 * nx, 2 * ny, 2 * nz
    ix = np.rint(p[0] / (a.length / gx)).astype(int)
    iy = np.rint((p[1] + a.width / 2) / (a.width / gy)).astype(int)
    iz = np.rint((p[2] + a.thickness / 2) / (a.thickness / gz)).astype(int)
    axes = (np.linspace(0.0, a.length, gx + 1), np.linspace(-a.width / 2, a.width / 2, gy + 1),
            np.linspace(-a.thickness / 2, a.thickness / 2, gz + 1))
    if np.any(m_lumped[dofs[0]] <= 0.0):
        raise SystemExit("row-sum lumping gave a point no positive mass")
    nodes = []
    for i in range(p.shape[1]):
        origin = ix[i] == 0 and 2 * iy[i] == gy and 2 * iz[i] == gz
        nodes.append({"name": "hinge" if origin else f"n{i}",
                      "position": [float(v) for v in p[:, i]],
                      "mass": float(m_lumped[dofs[0, i]])})
    modes = []
    for j in order:
        u = np.zeros(k.shape[0])
        u[free] = vecs[:, j]
        grid = np.zeros((gx + 1, gy + 1, gz + 1, 3))
        grid[ix, iy, iz, :] = u[dofs].T
        g = [np.gradient(grid[..., c], *axes, edge_order=1) for c in range(3)]
        # rotation = curl(u) / 2
        rot = 0.5 * np.stack([g[2][1] - g[1][2], g[0][2] - g[2][0], g[1][0] - g[0][1]], axis=-1)
        modes.append({
            "frequency": float(np.sqrt(lam[j])),
            "damping": a.damping,
            "translation": [[float(v) for v in u[dofs[:, i]]] for i in range(p.shape[1])],
            "rotation": [[float(v) for v in rot[ix[i], iy[i], iz[i]]] for i in range(p.shape[1])],
        })
    with open(a.out, "w") as f:
        json.dump({"nodes": nodes, "modes": modes}, f)
    hz = ", ".join(f"{np.sqrt(lam[j]) / (2 * np.pi):.3f}" for j in order)
    print(f"wrote {a.out}: {len(nodes)} nodes, {len(modes)} modes at {hz} Hz, "
          f"mass {m_lumped[dofs[0]].sum():.4f} kg")


if __name__ == "__main__":
    main()
