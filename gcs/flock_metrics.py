"""Flock measures, one implementation for the live GCS (positions from telemetry) and for the
regression criteria (positions from the SITL truth log).

Arrays: positions and velocities have shape (..., N, 3) (any leading time axes), arena NED,
metres and m/s. The measures are the common ones (docs/reference.md, Vasarhelyi et al. 2018):

- polarisation: the order parameter |mean of v_i / |v_i|| over the vehicles that move (1: all
  fly the same way, about 1/sqrt(N) for random headings);
- minimum pairwise and nearest-neighbour distances (centre to centre);
- connected components of the graph joining vehicles within a radius (1: one flock);
- collisions: pairs whose rotor discs touch (centres closer than two disc radii);
- outside the arena: beyond the cylinder's radius or above its height;
- offset error: the distance of each vehicle from its reference plus its commanded offset
  (the reference: the centroid of all vehicles, or one leader's position).

Pure numpy, no GCS state: `VehicleState`s become arrays in the caller.
"""

from __future__ import annotations

import math

import numpy as np


def pairwise_distances(pos: np.ndarray) -> np.ndarray:
    """(..., N, N) distances, inf on the diagonal (a vehicle is not its own neighbour)."""
    pos = np.asarray(pos, dtype=float)
    diff = pos[..., :, None, :] - pos[..., None, :, :]
    dist = np.sqrt(np.einsum("...ijk,...ijk->...ij", diff, diff))
    n = pos.shape[-2]
    dist[..., np.arange(n), np.arange(n)] = np.inf
    return dist


def min_pairwise_distance(pos: np.ndarray) -> np.ndarray:
    """(...) the closest two vehicles' distance (inf for fewer than two)."""
    return pairwise_distances(pos).min(axis=(-2, -1))


def nearest_neighbor_distances(pos: np.ndarray) -> np.ndarray:
    """(..., N) each vehicle's distance to its nearest neighbour."""
    return pairwise_distances(pos).min(axis=-1)


def polarisation(vel: np.ndarray, speed_min_mps: float = 0.1) -> np.ndarray:
    """(...) the order parameter over vehicles faster than speed_min_mps; NaN where fewer than
    two move (a hovering flock has no direction)."""
    vel = np.asarray(vel, dtype=float)
    speed = np.linalg.norm(vel, axis=-1)
    moving = speed > speed_min_mps
    unit = np.where(moving[..., None], vel / np.where(speed > 0, speed, 1.0)[..., None], 0.0)
    count = moving.sum(axis=-1)
    total = np.linalg.norm(unit.sum(axis=-2), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count >= 2, total / np.maximum(count, 1), math.nan)


def connected_components(pos: np.ndarray, radius_m: float) -> int:
    """Components of the graph joining vehicles within radius_m, at one instant; pos (N, 3)."""
    pos = np.asarray(pos, dtype=float).reshape(-1, 3)
    n = len(pos)
    if n == 0:
        return 0
    near = pairwise_distances(pos) <= radius_m
    seen = np.zeros(n, dtype=bool)
    components = 0
    for start in range(n):
        if seen[start]:
            continue
        components += 1
        stack = [start]
        seen[start] = True
        while stack:
            i = stack.pop()
            for j in np.flatnonzero(near[i] & ~seen).tolist():
                seen[j] = True
                stack.append(j)
    return components


def components_over_time(pos: np.ndarray, radius_m: float) -> np.ndarray:
    """(T,) connected components at each instant of pos (T, N, 3)."""
    return np.array([connected_components(p, radius_m) for p in np.asarray(pos)], dtype=int)


def collision_pairs(pos: np.ndarray, disc_radius_m: float) -> list[tuple[int, int]]:
    """Index pairs (i < j) whose rotor discs touch at any instant of pos (..., N, 3)."""
    close = np.asarray(pairwise_distances(pos) < 2.0 * disc_radius_m)
    touching = np.asarray(close.reshape(-1, *close.shape[-2:]).any(axis=0))
    i, j = np.nonzero(np.triu(touching, 1))
    return list(zip(i.tolist(), j.tolist(), strict=True))


def outside_arena(pos: np.ndarray, radius_m: float, height_m: float) -> np.ndarray:
    """(..., N) True where a vehicle is beyond the arena's radius or above its height."""
    pos = np.asarray(pos, dtype=float)
    return (np.hypot(pos[..., 0], pos[..., 1]) > radius_m) | (-pos[..., 2] > height_m)


def reference_points(pos: np.ndarray, leader_index: int | None = None) -> np.ndarray:
    """(..., 3) the flock reference: the centroid of all vehicles, or the leader's position."""
    pos = np.asarray(pos, dtype=float)
    return pos.mean(axis=-2) if leader_index is None else pos[..., leader_index, :]


def offset_errors(
    pos: np.ndarray, offsets_ned_m: np.ndarray, leader_index: int | None = None
) -> np.ndarray:
    """(..., N) each vehicle's distance from the reference plus its offset (offsets (N, 3))."""
    pos = np.asarray(pos, dtype=float)
    target = reference_points(pos, leader_index)[..., None, :] + np.asarray(offsets_ned_m, float)
    return np.linalg.norm(pos - target, axis=-1)
