"""The small public API of xxbot: one import for scripts and notebooks.

>>> from xxbot import api
>>> robot = api.default_robot()
>>> stairs = api.Terrain.staircase(rise=0.14, run=0.25, count=4)
>>> result = api.climb(robot, stairs)          # quasi-static climb (issue 3)
>>> result.summary                             # doctest: +SKIP

Names are resolved lazily, so ``from xxbot import api`` imports neither MuJoCo, matplotlib nor
Dask; each stage is imported the first time one of its names is used.

``result.summary.climbed`` (``result.success``) is the one verdict of a climb, the one
``xxbot climb`` prints and ``api.envelope`` tabulates as ``climbs``
(:func:`xxbot.statics.result.passes_verdict`: every station ok, a positive stability margin,
no more friction required than ``mu_static``).

BLAS threads: the statics are bit-identical only at a fixed BLAS thread count. The CLI
commands run with BLAS limited to one thread; ``api.climb`` and ``api.solve_station`` leave
your process's setting alone (they run with whatever it is), so for the CLI's numbers wrap them
in ``with api.limit_blas_threads(): ...`` (threadpoolctl; the previous setting is restored on
exit). ``api.envelope``, ``api.study`` and ``api.optimize`` limit it where their climbs run:
in their worker processes, and with ``jobs=1`` in your process for the sweep's duration only
(:mod:`xxbot.design.sweep`).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    # description
    "Robot": "xxbot.description.robot",
    "Body": "xxbot.description.robot",
    "Wheel": "xxbot.description.robot",
    "Spring": "xxbot.description.robot",
    "Track": "xxbot.description.robot",
    "load_robot": "xxbot.description.io",
    "save_robot": "xxbot.description.io",
    "default_robot": "xxbot.description.io",
    "robot_from_paper": "xxbot.description.paper",
    "Terrain": "xxbot.description.terrain",
    "InputError": "xxbot.errors",
    # kinematics and geometry
    "Kinematics": "xxbot.kinematics.forward",
    "Configuration": "xxbot.kinematics.state",
    "track_path": "xxbot.kinematics.track",
    "belt_path": "xxbot.geometry.belt",
    # statics
    "solve_station": "xxbot.statics.equilibrium",
    "climb": "xxbot.statics.climb",
    # dynamics
    "simulate": "xxbot.dynamics.simulate",
    "build_model": "xxbot.dynamics.model",
    "SimConfig": "xxbot.dynamics.model",
    # design
    "envelope": "xxbot.design.envelope",
    "study": "xxbot.design.study",
    "optimize": "xxbot.design.optimize",
    "limit_blas_threads": "xxbot.design.sweep",
    # report
    "draw_robot": "xxbot.report.drawing",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'xxbot.api' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
