"""Fan-shaped camera visibility by vectorised ray casting on a grid of visibility codes.

The codes (see :meth:`HouseGrid.visibility_codes`) say what a cell does to a ray: ``FREE`` lets it
through, ``HARD`` (wall, outside, obstacle) stops it but is itself seen, and a furniture index lets the
ray run across that furniture's top (seeing what stands on it) and stops it where it leaves the item.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        rows, cols = codes.shape
        off = self.offsets[heading]
        r, c = off[..., 0] + row, off[..., 1] + col
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols) & self.within[heading]
        rc, cc = np.where(inside, r, 0), np.where(inside, c, 0)
        ray_codes = np.where(inside, codes[rc, cc], HARD)
        seen = visible_along(ray_codes) & inside
        return np.unique(np.append(rc[seen] * cols + cc[seen], row * cols + col))


def sees(codes: np.ndarray, viewers: np.ndarray, target: tuple[int, int], depth: float) -> np.ndarray:
    """For each viewer cell, whether a camera there (facing it) would see the target cell.

    The 8 headings of 90 degrees cover every direction, so only range and occlusion matter.
    """
    viewers = np.asarray(viewers).reshape(-1, 2)
    tr, tc = target
    d = np.hypot(viewers[:, 0] - tr, viewers[:, 1] - tc)
    ok = d <= depth
    result = np.zeros(len(viewers), bool)
    if not ok.any():
        return result
    v = viewers[ok].astype(float)
    n = int(np.ceil(depth / STEP)) + 1
    s = np.linspace(0, 1, n + 1)[1:]
    pr = np.floor(0.5 + v[:, :1] + (tr - v[:, :1]) * s)
    pc = np.floor(0.5 + v[:, 1:] + (tc - v[:, 1:]) * s)
    ray_codes = codes[pr.astype(np.int64), pc.astype(np.int64)]
    # the viewer's own cell never occludes
    ray_codes = np.where((pr == v[:, :1]) & (pc == v[:, 1:]), FREE, ray_codes)
    result[ok] = visible_along(ray_codes)[:, -1]
    return result
