"""The nearest point of an intersection of half-spaces: the projection a buffered Voronoi cell
needs (separation.py), exact for the few constraints near one vehicle.

Problem: minimise |x - g|^2 subject to n_k . x >= b_k, k = 1..m, in 3-D. The answer is unique
(a convex set) and, by the KKT conditions, x = g + sum_k lam_k n_k over an active set of at most
three linearly independent constraints with lam_k >= 0, at least one of which g violates. Active
sets are tried smallest first, the constraints g violates most first: the usual case (g feasible,
or one neighbour in the way) costs one matrix product; a crowd costs at most C(m,2) + C(m,3)
small solves more. An empty intersection (a vehicle boxed in by keep-outs wider than the space
between them) is reported, not papered over: the caller decides what a vehicle does then.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class Projection:
    """point: the nearest feasible point (g itself when g is feasible; g when nothing is).
    active: indices of the constraints it lies on; multipliers: their lam_k (>= 0)."""

    point: np.ndarray
    feasible: bool
    active: tuple[int, ...] = ()
    multipliers: tuple[float, ...] = ()


def project(g: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> Projection:
    """The point of {x : normals @ x >= offsets} nearest g.

    g shape (3,); normals shape (m, 3) (non-zero rows); offsets shape (m,)."""
    g = np.asarray(g, dtype=float)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    offsets = np.asarray(offsets, dtype=float).reshape(-1)
    if normals.shape[0] != offsets.shape[0]:
        raise ValueError(f"{normals.shape[0]} normals but {offsets.shape[0]} offsets")
    tol = _TOL * (1.0 + float(np.max(np.abs(offsets), initial=0.0)))
    viol = offsets - normals @ g
    violated = viol > tol
    if not violated.any():
        return Projection(g.copy(), True)
    order = np.argsort(-viol, kind="stable")
    norm2 = np.einsum("ij,ij->i", normals, normals)

    # One face: x = g + (viol_k / |n_k|^2) n_k for each violated k, all checked in one product.
    cand = [int(k) for k in order if violated[k]]
    points = g + (viol[cand] / norm2[cand])[:, None] * normals[cand]
    ok = np.all(offsets - points @ normals.T <= 10.0 * tol, axis=1)
    if ok.any():
        j = int(np.argmax(ok))
        k = cand[j]
        return Projection(points[j], True, (k,), (float(viol[k] / norm2[k]),))

    for size in (2, 3):
        for subset in itertools.combinations(order.tolist(), size):
            if not any(violated[k] for k in subset):
                continue  # the optimum's active set holds a face g violates
            idx = list(subset)
            n = normals[idx]
            gram = n @ n.T
            if abs(float(np.linalg.det(gram))) < 1e-10 * float(np.trace(gram)) ** size:
                continue  # dependent normals: a smaller set covers this corner
            lam = np.linalg.solve(gram, viol[idx])
            if np.any(lam < -tol):
                continue
            x = g + n.T @ lam
            if np.all(offsets - normals @ x <= 10.0 * tol):
                return Projection(x, True, tuple(idx), tuple(float(v) for v in lam))
    return Projection(g.copy(), False)
