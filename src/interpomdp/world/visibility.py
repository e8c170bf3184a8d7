"""Fan-shaped camera visibility by ray casting on a grid of visibility codes.

The codes (see :meth:`HouseGrid.visibility_codes`) say what a cell does to a ray: ``FREE`` lets it
through, ``HARD`` (wall, outside, obstacle) stops it but is itself seen, and a furniture index lets the
ray run across that furniture's top (seeing what stands on it) and stops it where it leaves the item.
:func:`visible_along` states the rule on arrays; the fan and the line-of-sight test walk each ray in
compiled code (``_fan_cells``, ``_sees_last``) by the same rule, stopping where the ray does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from interpomdp.world.grid import FREE, HARD, HEADINGS

STEP = 0.5  # ray sampling step, in cells
FOV_DEG, DEPTH_M = 90.0, 2.0  # the camera's default field of view and depth (the paper's)


def visible_along(codes_on_rays: np.ndarray) -> np.ndarray:
    """Which samples of each ray (rows of ``codes_on_rays``, ordered outwards) are seen."""
    n_rays, n = codes_on_rays.shape
    idx = np.arange(n)
    hard = codes_on_rays == HARD
    first_hard = np.where(hard.any(1), hard.argmax(1), n)
    furn = codes_on_rays >= 0
    enter = np.where(furn.any(1), furn.argmax(1), n)
    item = codes_on_rays[np.arange(n_rays), np.minimum(enter, n - 1)]
    leave = (idx > enter[:, None]) & (codes_on_rays != item[:, None])
    exit_ = np.where(leave.any(1), leave.argmax(1), n)
    return (idx <= first_hard[:, None]) & (idx < exit_[:, None])


@numba.njit(cache=True, nogil=True)
def _fan_cells(codes, offsets, within, row, col):
    """Flat cells (sorted, unique) the rays of ``offsets`` (rays, samples, 2) from (row, col) see
    under :func:`visible_along`'s rule, the robot's own cell included."""
    rows, cols = codes.shape
    n_rays, n = offsets.shape[0], offsets.shape[1]
    out = np.empty(n_rays * n + 1, np.int64)
    k = 0
    for i in range(n_rays):
        item = -1
        for j in range(n):
            r, c = offsets[i, j, 0] + row, offsets[i, j, 1] + col
            if not (0 <= r < rows and 0 <= c < cols and within[i, j]):
                break  # off the map or past the depth: HARD, and not itself seen
            code = codes[r, c]
            if item >= 0:
                if code != item:
                    break  # the ray leaves the furniture it ran across
            elif code >= 0:
                item = code
            out[k] = r * cols + c
            k += 1
            if code == HARD:
                break
    out[k] = row * cols + col
    return np.unique(out[:k + 1])


@numba.njit(cache=True, nogil=True)
def _sees_last_each(codes, viewers, targets, ok, s):
    """(targets, viewers): whether the last sample of the ray from each viewer to each target (its
    samples ``floor(0.5 + v + (t - v) * s)``, ordered outwards) is seen under
    :func:`visible_along`'s rule, the viewer's own cell never occluding; False where not ``ok``."""
    n_t, n_v = ok.shape
    n = len(s)
    out = np.zeros((n_t, n_v), np.bool_)
    for i in range(n_t):
        tr, tc = targets[i, 0], targets[i, 1]
        for k in range(n_v):
            if not ok[i, k]:
                continue
            vr, vc = float(viewers[k, 0]), float(viewers[k, 1])
            item = -1
            seen = True
            for j in range(n):
                r = int(np.floor(0.5 + vr + (tr - vr) * s[j]))
                c = int(np.floor(0.5 + vc + (tc - vc) * s[j]))
                code = FREE if (r == viewers[k, 0] and c == viewers[k, 1]) else codes[r, c]
                if item >= 0:
                    if code != item:
                        seen = False
                        break
                elif code >= 0:
                    item = code
                if code == HARD and j < n - 1:
                    seen = False
                    break
            out[i, k] = seen
    return out


@dataclass(frozen=True)
class FanSensor:
    """A camera fan of ``fov_deg`` degrees and ``depth`` cells, for the 8 headings.

    ``offsets[h]`` holds (rays, samples, 2) cell offsets from the robot's cell, precomputed once so that
    a Sense is a gather and two reductions.
    """

    fov_deg: float
    depth: float  # in cells
    offsets: np.ndarray
    within: np.ndarray  # (8, rays, samples) bool: the sample's cell is within the depth

    @classmethod
    def make(cls, fov_deg: float = FOV_DEG, depth_cells: float = 8.0) -> FanSensor:
        if not 0 < fov_deg <= 360:
            raise ValueError(f"field of view {fov_deg} deg out of range (0, 360]")
        if depth_cells < 1:
            raise ValueError(f"camera depth {depth_cells} cells is below one cell")
        half = np.deg2rad(fov_deg) / 2
        n_rays = int(np.ceil(2 * half * depth_cells / STEP)) + 1
        t = np.arange(STEP, depth_cells + 1e-9, STEP)
        out = np.empty((8, n_rays, t.size, 2), np.int64)
        for h, (dr, dc) in enumerate(HEADINGS):
            phi = np.arctan2(dr, dc) + np.linspace(-half, half, n_rays)
            out[h, :, :, 0] = np.floor(0.5 + np.sin(phi)[:, None] * t)
            out[h, :, :, 1] = np.floor(0.5 + np.cos(phi)[:, None] * t)
        # a sample whose cell centre lies beyond the depth ends its ray there
        within = np.hypot(out[..., 0], out[..., 1]) <= depth_cells + 1e-9
        return cls(fov_deg, float(depth_cells), out, within)

    def visible_cells(self, codes: np.ndarray, row: int, col: int, heading: int) -> np.ndarray:
        """Flat indices (sorted, unique) of the cells seen from a pose; the robot's own cell included."""
        return _fan_cells(codes, self.offsets[heading], self.within[heading], int(row), int(col))


def sees(codes: np.ndarray, viewers: np.ndarray, target: tuple[int, int], depth: float) -> np.ndarray:
    """For each viewer cell, whether a camera there (facing it) would see the target cell.

    The 8 headings of 90 degrees cover every direction, so only range and occlusion matter.
    """
    return sees_each(codes, viewers, np.asarray([target]), depth)[0]


def sees_each(codes: np.ndarray, viewers: np.ndarray, targets: np.ndarray,
              depth: float) -> np.ndarray:
    """(targets, viewers) bool: :func:`sees` for each of ``targets`` (an (n, 2) array)."""
    viewers = np.asarray(viewers).reshape(-1, 2).astype(np.int64)
    targets = np.asarray(targets).reshape(-1, 2).astype(np.int64)
    ok = np.hypot(viewers[None, :, 0] - targets[:, None, 0],
                  viewers[None, :, 1] - targets[:, None, 1]) <= depth
    n = int(np.ceil(depth / STEP)) + 1
    return _sees_last_each(codes, viewers, targets, ok, np.linspace(0, 1, n + 1)[1:])
