"""Model files the toolkit ships (URDF/SDFormat), for tests, studies and examples.

``pendulum.urdf``: a 1 kg bob 0.5 m below a damped revolute joint, |torque| <= 3 N m;
``planar_arm4.urdf``: four links hanging from a fixed base, revolute joints about y with
effort limits (nv = 4: the numeric route); ``cart_double_pendulum.urdf``: a force-driven
cart carrying a double pendulum whose shoulder is actuated (nv = 3: both routes).
``arm7.urdf``: a 7-joint arm welded to the world, every joint actuated with an effort limit
(the numeric route); ``quadrotor.urdf``: one body with a floating base and four rotor frames
(its rotors are added by :mod:`systems.plants.rotorcraft`).
:func:`model_path` gives a file's path.
"""

from pathlib import Path

from systems.errors import ParameterError

MODELS_DIRECTORY = Path(__file__).resolve().parent
"""Where the model files are (package data of ``systems.plants.models``)."""


def model_path(name: str) -> Path:
    """The path of the shipped model file ``name`` (e.g. "planar_arm4.urdf")."""
    path = MODELS_DIRECTORY / str(name)
    if path.suffix not in (".urdf", ".sdf") or not path.is_file():
        shipped = sorted(p.name for p in MODELS_DIRECTORY.iterdir()
                         if p.suffix in (".urdf", ".sdf"))
        raise ParameterError(f"model_path: no shipped model {name!r}; the shipped models are "
                             f"{shipped}")
    return path
