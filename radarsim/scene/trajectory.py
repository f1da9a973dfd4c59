"""Walking trajectories for the sensor rig: collision-free paths through an office's free space
(0.3–1.5 m/s, turns in place, stops), 20 Hz poses, TUM text I/O (``t x y z qx qy qz qw``, sensor
frame x forward, y left, z up), and static viewpoints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from radarcore.poses import read_tum_rows, write_tum_rows

GRID_M = 0.1  #: free-space map resolution [m]
#: heights above the floor [m] in which an obstacle blocks the walker: the floor slab, rugs and
#: thresholds below it do not, nor ceilings, door lintels and lamps above it
WALKING_BAND_M = (0.2, 2.0)


def blocks_walking(bottom_m: float, top_m: float, floor_m: float = 0.0) -> bool:
    """Whether an obstacle spanning heights ``bottom_m``…``top_m`` [m] reaches into the walking
    band (``WALKING_BAND_M`` above ``floor_m``)."""
    return top_m > floor_m + WALKING_BAND_M[0] and bottom_m < floor_m + WALKING_BAND_M[1]


@dataclass(frozen=True)
class WalkConfig:
    duration_s: float = 30.0
    rate_hz: float = 20.0
    sensor_height_m: float = 1.0
    min_speed_m_per_s: float = 0.3
    max_speed_m_per_s: float = 1.5
    clearance_m: float = 0.45  #: distance kept from every obstacle [m]
    #: where the free space allows it, the walk keeps this far from obstacles [m], as people walk
    #: down the middle of a corridor and wide around corners: path steps nearer than this cost more,
    #: shortcuts may not cut closer than the path they replace, and waypoints and stops are drawn
    #: from the most open cells. 0 (default) = shortest paths, which pass ``clearance_m`` from
    #: corners: walks 1 m off the walls look more like real walks to the realism statistics but a
    #: network trained on them transferred worse to real frames (docs: realism results, walk clearance,
    #: 2026-12-15)
    preferred_clearance_m: float = 0.0
    yaw_rate_deg_per_s: float = 90.0  #: turning in place at corners
    stop_probability: float = 0.3  #: chance of a stop at each waypoint
    seed: int = 0


@dataclass
class Trajectory:
    """Poses at ``rate_hz``: times [s] ``[n]``, positions [m] ``[n, 3]``, yaw [rad] ``[n]``
    (level sensor; x forward along yaw)."""

    times_s: np.ndarray
    positions_m: np.ndarray
    yaw_rad: np.ndarray

    def __len__(self) -> int:
        return len(self.times_s)

    def rotation(self, i: int) -> np.ndarray:
        c, s = np.cos(self.yaw_rad[i]), np.sin(self.yaw_rad[i])
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def velocity(self, i: int) -> np.ndarray:
        """World-frame velocity [m/s] at pose i (central differences)."""
        j0, j1 = max(i - 1, 0), min(i + 1, len(self) - 1)
        if j1 == j0:
            return np.zeros(3)
        return (self.positions_m[j1] - self.positions_m[j0]) / (self.times_s[j1] - self.times_s[j0])

    def write_tum(self, path: str | Path) -> None:
        q = np.stack([np.zeros(len(self)), np.zeros(len(self)), np.sin(self.yaw_rad / 2), np.cos(self.yaw_rad / 2)], 1)
        write_tum_rows(path, np.column_stack([self.times_s, self.positions_m, q]))

    @classmethod
    def read_tum(cls, path: str | Path) -> Trajectory:
        """A TUM file's poses (checked by ``radarcore.poses.read_tum_rows``); the sensor is taken as
        level, so only the quaternions' yaw is kept."""
        rows = read_tum_rows(path)
        norm = np.linalg.norm(rows[:, 4:8], axis=1)
        qx, qy, qz, qw = (rows[:, 4:8] / norm[:, None]).T
        yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
        return cls(rows[:, 0], rows[:, 1:4], yaw)


def static_trajectory(position_m, yaw_deg: float, frames: int, rate_hz: float = 20.0) -> Trajectory:
    """A radar standing still: ``frames`` identical poses."""
    return Trajectory(np.arange(frames) / rate_hz, np.tile(np.asarray(position_m, float), (frames, 1)),
                      np.full(frames, np.radians(yaw_deg)))


def free_space(obstacles: list[tuple[np.ndarray, np.ndarray]], extent_m: tuple[float, float],
               clearance_m: float) -> np.ndarray:
    """Boolean grid ``[nx, ny]`` (cell = GRID_M) of positions at least ``clearance_m`` from every
    obstacle box and inside the floor."""
    return obstacle_distance(obstacles, extent_m) >= clearance_m


def obstacle_distance(obstacles: list[tuple[np.ndarray, np.ndarray]], extent_m: tuple[float, float]) -> np.ndarray:
    """Grid ``[nx, ny]`` (cell = GRID_M) of each position's distance [m] to the nearest obstacle
    box or the floor's edge."""
    nx, ny = int(np.ceil(extent_m[0] / GRID_M)), int(np.ceil(extent_m[1] / GRID_M))
    occupied = np.zeros((nx, ny), dtype=bool)
    for lo, hi in obstacles:
        i0, j0 = np.floor(np.asarray(lo) / GRID_M).astype(int)
        i1, j1 = np.ceil(np.asarray(hi) / GRID_M).astype(int)
        occupied[max(i0, 0):max(min(i1, nx), 0), max(j0, 0):max(min(j1, ny), 0)] = True
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    return ndimage.distance_transform_edt(~occupied) * GRID_M


class _Paths:
    """Cheapest 8-connected paths over the free cells of a grid (scipy's Dijkstra on a sparse
    graph, built once per walk): a step into a cell costs its length [cells] × ``cost_factor``
    there (1 everywhere: shortest paths)."""

    def __init__(self, free: np.ndarray, cost_factor: np.ndarray | None = None):
        from scipy.sparse import coo_matrix

        self.shape = free.shape
        factor = np.ones(free.shape) if cost_factor is None else cost_factor
        index = np.arange(free.size).reshape(free.shape)
        rows, cols, weights = [], [], []
        nx, ny = free.shape
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            src = (slice(max(-di, 0), nx - max(di, 0)), slice(max(-dj, 0), ny - max(dj, 0)))
            dst = (slice(max(di, 0), nx - max(-di, 0)), slice(max(dj, 0), ny - max(-dj, 0)))
            both = free[src] & free[dst]
            rows.append(index[src][both])
            cols.append(index[dst][both])
            weights.append(np.hypot(di, dj) * factor[dst][both])
        self.graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                                shape=(free.size, free.size)).tocsr()

    def between(self, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]] | None:
        """The cells of the cheapest path from ``start`` to ``goal``, or None if none joins them."""
        from scipy.sparse.csgraph import dijkstra

        a, b = np.ravel_multi_index(start, self.shape), np.ravel_multi_index(goal, self.shape)
        cost, previous = dijkstra(self.graph, indices=a, return_predecessors=True)
        if not np.isfinite(cost[b]):
            return None
        path = [b]
        while path[-1] != a:
            path.append(previous[path[-1]])
        return [tuple(int(v) for v in np.unravel_index(k, self.shape)) for k in path[::-1]]


def _line_cells(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid indices (rows, columns) of the cells on the straight line from cell ``a`` to cell ``b``
    (two samples per cell length)."""
    n = int(np.ceil(np.linalg.norm(b - a) * 2)) + 1
    pts = np.round(a[None] + (b - a)[None] * np.linspace(0, 1, n)[:, None]).astype(int)
    return pts[:, 0], pts[:, 1]


def _line_free(free: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    return bool(free[_line_cells(a, b)].all())


def _line_distance(distance: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Smallest obstacle distance [m] along the straight line from cell ``a`` to cell ``b``."""
    return float(distance[_line_cells(a, b)].min())


def _shortcut(free: np.ndarray, cells: list[tuple[int, int]], distance: np.ndarray | None = None) -> list[np.ndarray]:
    """Corners of ``cells`` joined by straight lines through free space; with ``distance`` (the
    obstacle distance map) a line may not pass closer to an obstacle than the cells it replaces."""
    points = [np.array(c, dtype=float) for c in cells]
    along = None if distance is None else np.array([distance[c] for c in cells])
    out = [points[0]]
    i = 0

    def keeps_away(i: int, j: int) -> bool:
        return along is None or _line_distance(distance, points[i], points[j]) >= along[i:j + 1].min() - GRID_M

    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not (_line_free(free, points[i], points[j]) and keeps_away(i, j)):
            j -= 1
        out.append(points[j])
        i = j
    return out


#: a waypoint lies at least this far from the last one [m] (if the free region allows it)
MIN_LEG_M = 3.0


def _next_goal(rng: np.random.Generator, here: np.ndarray, open_cells: np.ndarray, region: np.ndarray) -> np.ndarray:
    """A random waypoint ``MIN_LEG_M`` or more from ``here``: an open cell if one is that far,
    else any cell of the region, else the region's farthest cell (a room too small for a leg)."""
    for cells in (open_cells, region):
        far = cells[np.linalg.norm(cells - here, axis=1) * GRID_M >= MIN_LEG_M]
        if len(far):
            return far[rng.integers(len(far))]
    return region[np.argmax(np.linalg.norm(region - here, axis=1))]


def walk(obstacles: list[tuple[np.ndarray, np.ndarray]], extent_m: tuple[float, float],
         config: WalkConfig = WalkConfig()) -> Trajectory:
    """A seeded random walk through the largest free region: waypoints joined by paths that keep
    ``preferred_clearance_m`` from obstacles where they can (shortest paths without it), straight
    legs at a random speed, turns in place at corners, random stops."""
    rng = np.random.default_rng(config.seed)
    distance = obstacle_distance(obstacles, extent_m)
    free = distance >= config.clearance_m
    labels, n = ndimage.label(free)
    if n == 0:
        raise ValueError("no free space for the walk: the scene is too cluttered for clearance_m "
                         f"= {config.clearance_m} m")
    largest = 1 + int(np.argmax(ndimage.sum(free, labels, range(1, n + 1))))
    region = np.argwhere(labels == largest)
    cost_factor = None
    if config.preferred_clearance_m > 0:
        # 1 at the preferred distance and beyond, up to 1 + 3·(1 − clearance/preferred) at the minimum
        cost_factor = 1 + 3 * np.clip(1 - distance / config.preferred_clearance_m, 0, None)
        # waypoints and stops in the most open cells: the preferred distance, or the region's top decile
        room = distance[region[:, 0], region[:, 1]]
        open_cells = region[room >= min(config.preferred_clearance_m, float(np.quantile(room, 0.9)))]
    else:
        open_cells = region
    paths = _Paths(free, cost_factor)
    dt = 1.0 / config.rate_hz
    yaw_rate = np.radians(config.yaw_rate_deg_per_s)
    times, positions, yaws = [], [], []
    t = 0.0
    here = open_cells[rng.integers(len(open_cells))]
    yaw = rng.uniform(-np.pi, np.pi)

    def emit(p, y):
        nonlocal t
        times.append(t)
        positions.append([p[0] * GRID_M, p[1] * GRID_M, config.sensor_height_m])
        yaws.append(y)
        t += dt

    while t < config.duration_s:
        goal = _next_goal(rng, here, open_cells, region)
        cells = paths.between(tuple(here), tuple(goal))  # the region is connected: a path exists
        if len(cells) < 2:  # a one-cell region: stand still
            emit(here, yaw)
            continue
        corners = _shortcut(free, cells, None if cost_factor is None else distance)
        for a, b in zip(corners[:-1], corners[1:], strict=True):
            leg = b - a
            length = np.linalg.norm(leg)
            if length < 1e-9:
                continue
            heading = np.arctan2(leg[1], leg[0])
            turn = (heading - yaw + np.pi) % (2 * np.pi) - np.pi
            for k in range(1, int(abs(turn) / (yaw_rate * dt)) + 1):  # turn in place
                emit(a, yaw + np.sign(turn) * k * yaw_rate * dt)
            yaw = heading
            speed = rng.uniform(config.min_speed_m_per_s, config.max_speed_m_per_s) / GRID_M  # cells / s
            steps = max(1, int(np.ceil(length / (speed * dt))))
            for k in range(steps):
                emit(a + leg * (k / steps), yaw)
            if t >= config.duration_s:
                break
        here = np.asarray(corners[-1]).round().astype(int)
        if rng.random() < config.stop_probability:
            for _ in range(int(rng.uniform(1.0, 3.0) / dt)):
                emit(here, yaw)
    n_poses = int(config.duration_s * config.rate_hz)
    return Trajectory(np.asarray(times[:n_poses]), np.asarray(positions[:n_poses]), np.asarray(yaws[:n_poses]))
