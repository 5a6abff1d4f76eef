#!/usr/bin/env python3
"""Writes the modal data of a clamped-free tube, for a `kind = "modal"` body: an Euler-Bernoulli
finite-element model (Hermite elements bending in y and in z, lumped nodal masses, the nodal
rotations condensed out, the sections' torsional inertia at the nodes), its lowest modes in the
JSON layout of docs/model-format.md ("Modal bodies").

    python3 scripts/fe_beam_modal.py [--elements 24] [--modes 4] [--out models/modal_boom.json]

Needs numpy. What it writes is a test of the format as much as a model: tests/modal.rs builds
the same data independently (in Rust) and checks it against the uniform beam.
"""
import argparse
import json

import numpy as np

LENGTH = 4.0                      # m
OUTER, WALL = 0.05, 0.004         # m: a 50 mm tube with a 4 mm wall
DENSITY, MODULUS = 2700.0, 70e9   # aluminium


def section():
    ri = OUTER / 2 - WALL
    area = np.pi * ((OUTER / 2) ** 2 - ri ** 2)
    second = np.pi / 4 * ((OUTER / 2) ** 4 - ri ** 4)
    return area, second


def modes_of(n):
    """The condensed stiffness of one bending plane and the nodal masses, for n elements."""
    area, second = section()
    h = LENGTH / n
    ei = MODULUS * second
    ke = ei / h ** 3 * np.array([[12, 6 * h, -12, 6 * h],
                                 [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                 [-12, -6 * h, 12, -6 * h],
                                 [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    k = np.zeros((2 * n + 2, 2 * n + 2))
    for e in range(n):
        k[2 * e:2 * e + 4, 2 * e:2 * e + 4] += ke
    k = k[2:, 2:]                                  # clamped at node 0
    w, t = np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)
    ktt_inv = np.linalg.inv(k[np.ix_(t, t)])
    kwt = k[np.ix_(w, t)]
    kc = k[np.ix_(w, w)] - kwt @ ktt_inv @ kwt.T
    m = np.full(n, DENSITY * area * h)
    m[-1] *= 0.5
    s = kc / np.sqrt(np.outer(m, m))
    lam, u = np.linalg.eigh(0.5 * (s + s.T))
    shapes = u / np.sqrt(m)[:, None]               # w of each mode at nodes 1..n
    rotations = -(ktt_inv @ kwt.T) @ shapes        # the slopes dw/dx there
    return np.sqrt(lam), shapes, rotations, m, h


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=24)
    ap.add_argument("--modes", type=int, default=4, help="even: as many in y as in z")
    ap.add_argument("--out", default="models/modal_boom.json")
    a = ap.parse_args()
    n = a.elements
    area, second = section()
    freq, shapes, slopes, m, h = modes_of(n)
    jx = 2 * DENSITY * second * h                  # torsional inertia of a node's segment
    nodes = [{"name": "root", "position": [0.0, 0.0, 0.0], "mass": 0.5 * DENSITY * area * h}]
    for i in range(1, n + 1):
        nodes.append({"name": "tip" if i == n else f"n{i}", "position": [i * h, 0.0, 0.0],
                      "mass": float(m[i - 1]),
                      "inertia": [[jx * m[i - 1] / (DENSITY * area * h), 0, 0], [0, 0, 0], [0, 0, 0]]})
    modes = []
    # The bending modes in y (rotation about +z = +dw/dx) and in z (about y = -dw/dx), the same
    # frequencies for the round tube, lowest first.
    for k in range(a.modes // 2):
        for plane in ("y", "z"):
            tr = [[0.0, 0.0, 0.0]] + [[0.0, float(v), 0.0] if plane == "y" else [0.0, 0.0, float(v)]
                                      for v in shapes[:, k]]
            ro = [[0.0, 0.0, 0.0]] + [[0.0, 0.0, float(s)] if plane == "y" else [0.0, -float(s), 0.0]
                                      for s in slopes[:, k]]
            modes.append({"frequency": float(freq[k]), "damping": 0.005, "translation": tr,
                          "rotation": ro})
    with open(a.out, "w") as f:
        json.dump({"nodes": nodes, "modes": modes}, f, indent=1)
    print(f"wrote {a.out}: {n + 1} nodes, {len(modes)} modes at "
          + ", ".join(f"{w / (2 * np.pi):.3f}" for w in freq[:a.modes // 2]) + " Hz")


if __name__ == "__main__":
    main()
