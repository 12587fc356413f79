"""Replays of closed-loop runs in Drake's Meshcat, recorded to standalone HTML files.

    >>> scene = scene_for_plant(plant, tube)
    >>> animate_runs(scene, result.trajectories, "replay.html", "pendulum, tube run")

Modules
-------
recording.py   tracks, frames, the Meshcat session, ``record_animation``, ``animate_runs``
scenes.py      a model's own geometry (pendulum, ``cart_pole.sdf``, ``Acrobot.urdf``) and
               ``scene_for_plant``
bodies.py      Meshcat shapes: a vehicle over obstacles and a tube, a point in state space
"""

from diagrams.animation.bodies import PlanarVehicleScene, StateSpaceScene
from diagrams.animation.recording import (
    TRACK_COLORS,
    Animation,
    AnimationOptions,
    Frames,
    ReplayTrack,
    Scene,
    animate_runs,
    meshcat_session,
    record_animation,
)
from diagrams.animation.scenes import (
    ACROBOT_URDF,
    CART_POLE_SDF,
    MultibodyScene,
    acrobot_scene,
    cart_pole_scene,
    pendulum_scene,
    scene_for_plant,
)

__all__ = [
    "ACROBOT_URDF", "CART_POLE_SDF", "TRACK_COLORS", "Animation", "AnimationOptions", "Frames",
    "MultibodyScene", "PlanarVehicleScene", "ReplayTrack", "Scene", "StateSpaceScene",
    "acrobot_scene", "animate_runs", "cart_pole_scene", "meshcat_session", "pendulum_scene",
    "record_animation", "scene_for_plant",
]
