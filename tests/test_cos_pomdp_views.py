"""COS-POMDP's incremental views and compiled belief update give what a fresh computation gives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.agents.cos_pomdp import CorrelationalBelief
from interpomdp.agents.cos_pomdp.planner import LocalModel, NearestViews, PoseViews, _faces_closer
from interpomdp.robot import Detection, Observation
from interpomdp.world.grid import HARD, HEADINGS
from interpomdp.world.houses import load_grid
from interpomdp.world.visibility import FanSensor

SMALL = HOUSES_DIR / "zgao_houses_20_house_1.json"

pytestmark = pytest.mark.skipif(not SMALL.exists(), reason=f"{HOUSES_DIR} not found")


@pytest.fixture(scope="module")
def house():
    grid = load_grid(SMALL)
    return grid, grid.visibility_codes(), FanSensor.make(90.0, 8.0)


def _with_obstacles(codes: np.ndarray, stand: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``codes`` with ``n`` standing cells turned into obstacles (HARD, as the agent's map codes
    them)."""
    out = codes.copy()
    cells = np.argwhere(stand)
    for r, c in cells[np.random.default_rng(seed).choice(len(cells), n, replace=False)]:
        out[r, c] = HARD
    return out


def _nearest_reference(codes: np.ndarray, stand: np.ndarray, fan: FanSensor) -> np.ndarray:
    """Per cell the nearest standing cell (ties to the first in row-major order) whose four fans
    see it, from every standing cell's rays."""
    cols = codes.shape[1]
    best = np.full(codes.size, -1)
    dist = np.full(codes.size, np.inf)
    for r, c in np.argwhere(stand):
        seen = np.unique(np.concatenate([fan.visible_cells(codes, r, c, h) for h in (0, 2, 4, 6)]))
        d = (seen // cols - r) ** 2 + (seen % cols - c) ** 2
        closer = d < dist[seen]
        best[seen[closer]], dist[seen[closer]] = r * cols + c, d[closer]
    return best.reshape(codes.shape)


def test_nearest_views_updated_after_obstacles_equal_a_fresh_table(house):
    grid, codes, fan = house
    stand = grid.free.copy()
    views = NearestViews(fan, codes.shape)
    assert np.array_equal(views.table(codes, stand), _nearest_reference(codes, stand, fan))
    changed = _with_obstacles(codes, stand, 6, seed=0)
    fewer = stand & (changed != HARD)
    fewer[: fewer.shape[0] // 3] = False  # and a third of the house out of reach
    expected = _nearest_reference(changed, fewer, fan)
    assert not np.array_equal(expected, views.best)  # the change matters
    assert np.array_equal(views.table(changed, fewer), expected)
    # the copy a later mission starts from is the table of the known map, whatever came after
    first = NearestViews.of(fan, codes, stand)
    first.table(changed, fewer)
    assert np.array_equal(NearestViews.of(fan, codes, stand).table(codes, stand),
                          _nearest_reference(codes, stand, fan))


def test_pose_views_forget_the_poses_near_a_changed_cell_and_see_what_the_fan_sees(house):
    grid, codes, fan = house
    cols = codes.shape[1]
    coords = np.argwhere(np.ones(codes.shape, bool))
    views = PoseViews(fan, codes)
    poses = [(int(r), int(c), h) for r, c in np.argwhere(grid.free)[::53][:10] for h in (0, 3, 6)]

    def check(model, on):
        for r, c, h in poses:
            expected = set(fan.visible_cells(on, r, c, h).tolist())
            near = [i for i in range(len(coords)) if np.abs(coords[i] - (r, c)).max() <= 9][::2]
            assert [model.sees(r, c, h, i) for i in near] == [
                int(coords[i, 0] * cols + coords[i, 1]) in expected for i in near]

    check(LocalModel(~grid.free, codes, fan, coords, views=views), codes)
    cast = views.known.copy()
    assert cast.any()
    changed = codes.copy()
    r, c, _ = poses[0]
    changed[min(r + 2, codes.shape[0] - 1), c] = HARD  # an obstacle two cells from a pose
    model = LocalModel(~grid.free, changed, fan, coords, views=views)
    assert (cast & ~views.known).any() and (cast & views.known).any()  # some forgotten, not all
    check(model, changed)


def test_faces_closer_is_the_floating_point_angle_comparison():
    headings = HEADINGS.astype(np.int64)

    def error(h, dr, dc):
        off = math.atan2(dr, dc) - math.atan2(headings[h, 0], headings[h, 1])
        return abs(math.atan2(math.sin(off), math.cos(off)))

    for dr in range(-40, 41):
        for dc in range(-40, 41):
            for h in range(8):
                for h2 in ((h + 1) % 8, (h + 7) % 8):
                    assert _faces_closer(headings, dr, dc, h2, h) == (
                        error(h2, dr, dc) < error(h, dr, dc)), (dr, dc, h, h2)


def test_correlated_nulls_are_the_disk_counts_of_the_seen_cells_to_the_last_bit():
    rng = np.random.default_rng(3)
    space = rng.random((40, 60)) < 0.8
    cell_m, false_rate = 0.25, 0.1
    correlated = [("Near", 1.2), ("Far", 3.1)]  # a close pair and a far one
    belief = CorrelationalBelief(space, correlated, cell_m, false_rate)
    reference = belief.probs.copy()
    for step in range(4):
        seen = np.flatnonzero(space.reshape(-1) & (rng.random(space.size) < 0.05))
        obs = Observation((), (), seen, np.zeros(0, np.int64), ())
        belief.update(obs, "Target")
        # the old scatter: per seen cell, +1 on every cell of its disk; then Bayes' rule
        lik = np.ones(belief.flat.size)
        idx = belief.index[seen]
        idx = idx[idx >= 0]
        lik[idx] = 0.0
        for _, d_m in correlated:
            radius = d_m / cell_m
            y, x = np.mgrid[-math.ceil(radius):math.ceil(radius) + 1, -math.ceil(radius):
                            math.ceil(radius) + 1]
            close = d_m < 2.0
            kernel = np.hypot(y, x) <= radius if close else np.hypot(y, x) < radius
            count = np.zeros(space.shape)
            for r, c in belief.coords[idx]:
                for dr, dc in np.argwhere(kernel) - kernel.shape[0] // 2:
                    if 0 <= r + dr < space.shape[0] and 0 <= c + dc < space.shape[1]:
                        count[r + dr, c + dc] += 1.0
            inside = count[belief.coords[:, 0], belief.coords[:, 1]]
            if not close:
                inside = idx.size - inside
            norm = next(n for t, *_, n in belief.classes if t == ("Near" if close else "Far"))
            lik *= (1 - false_rate) * np.clip(1.0 - inside / norm, 0.0, 1.0) + false_rate
        reference = reference * lik
        reference = reference / reference.sum()
        assert np.array_equal(belief.probs, reference), step
    # a sighting of a correlated class still takes its detection branch
    r, c = belief.coords[0]
    belief.update(Observation((), (Detection("Near", (int(r), int(c)), -1, 0.0),), np.zeros(0, np.int64),
                              np.zeros(0, np.int64), ()), "Target")
    assert np.isclose(belief.probs.sum(), 1.0)


def test_disk_counts_by_fft_are_the_direct_counts():
    from scipy import ndimage

    from interpomdp.agents.cos_pomdp.models import _convolve_same, _disk

    rng = np.random.default_rng(5)
    for _ in range(20):
        mask = (rng.random(tuple(rng.integers(3, 70, 2))) < rng.random()).astype(float)
        radius = rng.uniform(0.5, 12.0)
        kernel = (_disk(radius) <= radius).astype(float)
        direct = ndimage.convolve(mask, kernel, mode="constant", cval=0.0)
        assert np.array_equal(np.rint(_convolve_same(mask, kernel)), direct)
