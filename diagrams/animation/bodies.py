"""Animation scenes in Meshcat's own shapes: a vehicle over obstacles, a point in state space.

Both follow :class:`~diagrams.animation.recording.Scene`. Each track is a body of its own
colour (``diagrams.animation.recording.TRACK_COLORS``) with its whole path drawn as a
line of that colour; the body moves along it.

- :class:`PlanarVehicleScene`: a box with a white nose at (x, y) heading psi
  (radians from the x axis) on the floor, with obstacles (grey), the target
  (gold), a tube's cells (light blue points) and the reference (blue line).
  ``for_tube`` (the unicycle's tube) and ``for_scots_vehicle`` (SCOTS v0.2's
  vehicle example) build the usual ones.
- :class:`StateSpaceScene`: a ball in two or three state coordinates, each
  mapped affinely onto [-1, 1] over the range of everything drawn (the
  caption lists the ranges), with the reference and a tube's cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagrams.animation.recording import TRACK_COLORS, Frames
from systems.box import Box
from systems.errors import DimensionError, ParameterError
from systems.plants.scots_vehicle import SCOTS_VEHICLE_OBSTACLES, SCOTS_VEHICLE_TARGET
from systems.validation import finite_array, instance_of, integer, positive_real

MAX_REGION_POINTS = 20_000
"""A tube's cells beyond this are thinned (every k-th cell) before drawing."""

BODY_FRACTION = 0.04
"""Default body length of a vehicle: this fraction of the drawn area's diagonal."""


def _rgba(rgb, alpha: float = 1.0):
    from pydrake.geometry import Rgba

    return Rgba(float(rgb[0]), float(rgb[1]), float(rgb[2]), alpha)


def _color(k: int) -> tuple[float, float, float]:
    return TRACK_COLORS[k % len(TRACK_COLORS)]


def _thinned(points: np.ndarray) -> np.ndarray:
    step = max(1, int(np.ceil(len(points) / MAX_REGION_POINTS)))
    return points[::step]


def _point_cloud(meshcat, path: str, points: np.ndarray, size: float, rgb) -> None:
    """Points (N, 3) as one Meshcat point cloud."""
    from pydrake.perception import PointCloud

    cloud = PointCloud(len(points))
    cloud.mutable_xyzs()[:] = points.T
    meshcat.SetObject(path, cloud, size, _rgba(rgb))


def _line(meshcat, path: str, points: np.ndarray, rgb, width: float = 2.0) -> None:
    """A polyline through points (3, N)."""
    if points.shape[1] >= 2:
        meshcat.SetLine(path, np.ascontiguousarray(points, dtype=float), width, _rgba(rgb))


def _flat_box(box: Box, name: str) -> tuple[np.ndarray, np.ndarray]:
    if box.dim < 2:
        raise DimensionError(f"{name} must have at least 2 dimensions (x, y), got {box.dim}")
    return np.asarray(box.lower[:2], float), np.asarray(box.upper[:2], float)


@dataclass(frozen=True, eq=False)
class PlanarVehicleScene:
    """A vehicle at (x, y) = state[position_indices], heading state[heading_index].

    Attributes
    ----------
    obstacles : tuple of Box
        Their first two dimensions (x, y) are drawn.
    target : Box, optional
    workspace : Box, optional
        The floor; default: the bounding box of everything drawn.
    region_points : ndarray (N, >= 2), optional
        E.g. a tube's cell centres; columns ``position_indices`` are drawn.
    reference : ndarray (>= 2, K), optional
        Reference states (rows ``position_indices`` drawn).
    position_indices : (int, int)
    heading_index : int or None
        None: the body keeps its orientation.
    body_length : float, optional
        [m]; default ``BODY_FRACTION`` of the drawn area's diagonal.
    description : str
    """

    obstacles: tuple = ()
    target: Box | None = None
    workspace: Box | None = None
    region_points: np.ndarray | None = None
    reference: np.ndarray | None = None
    position_indices: tuple[int, int] = (0, 1)
    heading_index: int | None = 2
    body_length: float | None = None
    description: str = "vehicle over its workspace"

    def __post_init__(self):
        for k, obstacle in enumerate(self.obstacles):
            instance_of(obstacle, f"PlanarVehicleScene.obstacles[{k}]", Box)
        for name in ("target", "workspace"):
            if getattr(self, name) is not None:
                instance_of(getattr(self, name), f"PlanarVehicleScene.{name}", Box)
        for k, index in enumerate(self.position_indices):
            integer(index, f"PlanarVehicleScene.position_indices[{k}]", lower=0)
        if self.heading_index is not None:
            integer(self.heading_index, "PlanarVehicleScene.heading_index", lower=0)
        if self.body_length is not None:
            positive_real(self.body_length, "PlanarVehicleScene.body_length")
        if self.region_points is not None:
            object.__setattr__(self, "region_points", finite_array(
                self.region_points, "PlanarVehicleScene.region_points", shape=(None, None)))
        if self.reference is not None:
            object.__setattr__(self, "reference", finite_array(
                self.reference, "PlanarVehicleScene.reference", shape=(None, None)))

    @classmethod
    def for_tube(cls, tube, obstacles: tuple = (), description: str = "") -> PlanarVehicleScene:
        """A tube's cells (x, y of their centres), its reference nodes and its goal box."""
        centres = tube.grid.centers(np.flatnonzero(tube.domain))
        return cls(obstacles=tuple(obstacles), target=tube.goal_box,
                   region_points=_thinned(centres), reference=tube.node_states.T,
                   description=description or "vehicle in its tube (cells light blue, reference "
                   "blue, goal gold)")

    @classmethod
    def for_scots_vehicle(cls) -> PlanarVehicleScene:
        """SCOTS v0.2's vehicle example: [0, 10]^2, 15 obstacles, target [9, 9.5] x [0, 0.5]."""
        obstacles = tuple(Box([x_lo, y_lo], [x_hi, y_hi])
                          for x_lo, x_hi, y_lo, y_hi in SCOTS_VEHICLE_OBSTACLES)
        return cls(obstacles=obstacles, target=SCOTS_VEHICLE_TARGET,
                   workspace=Box([0.0, 0.0], [10.0, 10.0]),
                   description="SCOTS vehicle: obstacles grey, target gold")

    def record(self, meshcat, frames: Frames) -> tuple[str, ...]:
        from pydrake.geometry import Box as BoxShape
        from pydrake.geometry import Sphere
        from pydrake.math import RigidTransform, RotationMatrix

        xy = [self._xy(states) for states in frames.states]
        lower, upper = self._extent(xy)
        length = self.body_length or BODY_FRACTION * float(np.hypot(*(upper - lower)))
        self._draw_static(meshcat, lower, upper, length)
        for k, path in enumerate(xy):
            _line(meshcat, f"tracks/{k}/path", np.vstack([path, np.full(path.shape[1], 0.02)]),
                  _color(k))
            meshcat.SetObject(f"tracks/{k}/body", BoxShape(length, 0.5 * length, 0.3 * length),
                              _rgba(_color(k)))
            meshcat.SetObject(f"tracks/{k}/body/nose", Sphere(0.15 * length),
                              _rgba((1.0, 1.0, 1.0)))
            meshcat.SetTransform(f"tracks/{k}/body/nose",
                                 RigidTransform([0.5 * length, 0.0, 0.1 * length]))
        centre = 0.5 * (lower + upper)
        size = float(np.max(upper - lower))
        meshcat.SetCameraPose(np.array([centre[0], centre[1] - 0.6 * size, 1.1 * size]),
                              np.array([centre[0], centre[1], 0.0]))
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.StartRecording(frames.frames_per_second, False)
        for k, states in enumerate(frames.states):
            for f in range(frames.count):
                heading = 0.0 if self.heading_index is None else float(states[self.heading_index,
                                                                               f])
                pose = RigidTransform(RotationMatrix.MakeZRotation(heading),
                                      [xy[k][0, f], xy[k][1, f], 0.15 * length])
                meshcat.SetTransform(f"tracks/{k}/body", pose,
                                     time_in_recording=float(frames.recording_times[f]))
        meshcat.StopRecording()
        return tuple(f"{label}: {_color_name(k)}" for k, label in enumerate(frames.labels))

    def _xy(self, states: np.ndarray) -> np.ndarray:
        needed = max(self.position_indices + ((self.heading_index,) if self.heading_index
                                              is not None else ()))
        if states.shape[0] <= needed:
            raise DimensionError(f"PlanarVehicleScene: states of size {states.shape[0]} have no "
                                 f"entry {needed} (position_indices {self.position_indices}, "
                                 f"heading_index {self.heading_index})")
        return states[list(self.position_indices)]

    def _extent(self, xy: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        if self.workspace is not None:
            return _flat_box(self.workspace, "PlanarVehicleScene.workspace")
        points = [p.T for p in xy]
        if self.reference is not None:
            points.append(self.reference[list(self.position_indices)].T)
        if self.region_points is not None:
            points.append(self.region_points[:, list(self.position_indices)])
        for box in self.obstacles + ((self.target,) if self.target is not None else ()):
            corners = np.array(_flat_box(box, "PlanarVehicleScene box"))
            points.append(corners[np.all(np.isfinite(corners), axis=1)])
        stacked = np.vstack(points)
        lower, upper = stacked.min(axis=0), stacked.max(axis=0)
        margin = 0.05 * max(float(np.max(upper - lower)), 1.0)
        return lower - margin, upper + margin

    def _draw_static(self, meshcat, lower, upper, length: float) -> None:
        from pydrake.geometry import Box as BoxShape
        from pydrake.math import RigidTransform

        def slab(path, lo, hi, height, rgb, alpha=1.0):
            lo, hi = np.maximum(lo, lower), np.minimum(hi, upper)  # unbounded boxes: clipped
            if np.any(hi <= lo):
                return
            meshcat.SetObject(path, BoxShape(*(hi - lo), height), _rgba(rgb, alpha))
            meshcat.SetTransform(path, RigidTransform([*(0.5 * (lo + hi)), 0.5 * height]))

        slab("scene/floor", lower, upper, 0.002, (0.93, 0.93, 0.93))
        for k, obstacle in enumerate(self.obstacles):
            slab(f"scene/obstacles/{k}", *_flat_box(obstacle, "obstacle"), 0.5 * length,
                 (0.4, 0.4, 0.4))
        if self.target is not None:
            slab("scene/target", *_flat_box(self.target, "target"), 0.01, (1.0, 0.8, 0.0), 0.8)
        if self.region_points is not None:
            cells = self.region_points[:, list(self.position_indices)]
            _point_cloud(meshcat, "scene/region", np.column_stack(
                [cells, np.full(len(cells), 0.005)]), 0.02 * length, (0.6, 0.8, 1.0))
        if self.reference is not None:
            ref = self.reference[list(self.position_indices)]
            _line(meshcat, "scene/reference", np.vstack([ref, np.full(ref.shape[1], 0.01)]),
                  (0.0, 0.2, 0.9), 3.0)


COLOR_NAMES = ("red", "blue", "green", "orange", "purple", "teal")


def _color_name(k: int) -> str:
    return COLOR_NAMES[k % len(COLOR_NAMES)]


@dataclass(frozen=True, eq=False)
class StateSpaceScene:
    """A ball at two or three state coordinates, each scaled onto [-1, 1].

    Attributes
    ----------
    state_names : tuple of str
        Names of every state (for the caption).
    indices : tuple of int
        The 2 or 3 states drawn as x, y (and z).
    reference : ndarray (n, K), optional
        Reference states (all n rows; ``indices`` drawn).
    region_points : ndarray (N, n), optional
        E.g. a tube's cell centres.
    description : str
    """

    state_names: tuple[str, ...] = ()
    indices: tuple[int, ...] = (0, 1, 2)
    reference: np.ndarray | None = None
    region_points: np.ndarray | None = None
    description: str = "the state in state space"

    def __post_init__(self):
        if len(self.indices) not in (2, 3):
            raise ParameterError(f"StateSpaceScene.indices must name 2 or 3 states, got "
                                 f"{self.indices}")
        for k, index in enumerate(self.indices):
            integer(index, f"StateSpaceScene.indices[{k}]", lower=0)
        for name in ("reference", "region_points"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, finite_array(
                    getattr(self, name), f"StateSpaceScene.{name}", shape=(None, None)))

    def record(self, meshcat, frames: Frames) -> tuple[str, ...]:
        from pydrake.geometry import Sphere
        from pydrake.math import RigidTransform

        rows = list(self.indices)
        if frames.states[0].shape[0] <= max(rows):
            raise DimensionError(f"StateSpaceScene: states of size {frames.states[0].shape[0]} "
                                 f"have no entry {max(rows)} (indices {self.indices})")
        drawn = [s[rows] for s in frames.states]
        extras = [self.reference[rows] if self.reference is not None else None,
                  self.region_points[:, rows].T if self.region_points is not None else None]
        lower, upper = _range(drawn + [e for e in extras if e is not None])
        scale = _Scale(lower, upper)
        self._draw_static(meshcat, scale, extras)
        for k, path in enumerate(drawn):
            _line(meshcat, f"tracks/{k}/path", scale(path), _color(k))
            meshcat.SetObject(f"tracks/{k}/ball", Sphere(0.04), _rgba(_color(k)))
        meshcat.SetCameraPose(np.array([2.2, -3.0, 2.0 if len(rows) == 3 else 3.5]),
                              np.zeros(3))
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.StartRecording(frames.frames_per_second, False)
        for k, path in enumerate(drawn):
            points = scale(path)
            for f in range(frames.count):
                meshcat.SetTransform(f"tracks/{k}/ball", RigidTransform(points[:, f]),
                                     time_in_recording=float(frames.recording_times[f]))
        meshcat.StopRecording()
        axes = [f"{axis} = {self._name(i)} in [{lo:.3g}, {hi:.3g}]"
                for axis, i, lo, hi in zip("xyz", rows, lower, upper, strict=False)]
        return ("axes (each scaled onto [-1, 1]): " + ", ".join(axes),
                *(f"{label}: {_color_name(k)}" for k, label in enumerate(frames.labels)))

    def _name(self, index: int) -> str:
        return self.state_names[index] if index < len(self.state_names) else f"x[{index}]"

    def _draw_static(self, meshcat, scale, extras) -> None:
        axes = np.eye(3)[:len(self.indices)]
        for axis, rgb in zip(axes, ((0.8, 0.1, 0.1), (0.1, 0.6, 0.1), (0.1, 0.1, 0.8)),
                             strict=False):
            _line(meshcat, f"scene/axes/{int(np.argmax(axis))}",
                  np.column_stack([-1.1 * axis, 1.1 * axis]), rgb, 1.0)
        reference, region = extras
        if region is not None:
            _point_cloud(meshcat, "scene/region", scale(_thinned(region.T).T).T, 0.01,
                         (0.6, 0.8, 1.0))
        if reference is not None:
            _line(meshcat, "scene/reference", scale(reference), (0.0, 0.2, 0.9), 3.0)


def _range(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    stacked = np.hstack(arrays)
    lower, upper = stacked.min(axis=1), stacked.max(axis=1)
    flat = upper - lower <= 1e-12
    return np.where(flat, lower - 1.0, lower), np.where(flat, upper + 1.0, upper)


class _Scale:
    """x -> 2 (x - lower) / (upper - lower) - 1 per row, padded to 3 rows with zeros."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray):
        self.lower, self.width = lower, upper - lower

    def __call__(self, values: np.ndarray) -> np.ndarray:
        scaled = 2.0 * (values - self.lower[:, None]) / self.width[:, None] - 1.0
        return np.vstack([scaled, np.zeros((3 - scaled.shape[0], scaled.shape[1]))])
