"""smarod: the Cosserat-rod model of the smarod continuum robot, as a native module.

The solver is the Rust crate smarod-cosserat, the same code the controller runs. Inputs and
outputs are numpy arrays; tensions are in N, positions in mm, loads in g (as in the CLI),
everything inside is SI.

    >>> import smarod
    >>> robot = smarod.Robot.paper()
    >>> shape = robot.forward([2.0, 0.0, 0.0])
    >>> ik = robot.inverse(shape.tip_mm[:2])
    >>> batch = robot.forward_batch(np.random.uniform(0, 3, (100_000, 3)))   # GIL released
"""

from __future__ import annotations

import enum

from smarod._native import (
    MAX_LOAD_G,
    MAX_TENSION_N,
    VERSION,
    ForwardBatch,
    ForwardResult,
    InverseBatch,
    InverseResult,
    Measurement,
    Robot,
    SimPlant,
    SolveError,
    TrackReport,
    WeighReport,
    handover,
    pick_and_place,
    pick_and_track,
    track,
    weigh,
)

from smarod.log import read_log, read_log_metadata

__version__: str = VERSION


class Status(enum.IntEnum):
    """Why a batch row failed (`ForwardBatch.status`, `InverseBatch.status`); 0 is success."""

    OK = 0
    NOT_CONVERGED = 1
    SINGULAR_JACOBIAN = 2
    NON_FINITE = 3
    TENSION_OUT_OF_RANGE = 4
    LOAD_OUT_OF_RANGE = 5
    GRAVITY_NOT_UNIT = 6
    TARGET_UNREACHABLE = 7
    INVALID_PARAMETER = 8
    OTHER = 255


__all__ = [
    "MAX_LOAD_G",
    "MAX_TENSION_N",
    "ForwardBatch",
    "ForwardResult",
    "InverseBatch",
    "InverseResult",
    "Measurement",
    "Robot",
    "SimPlant",
    "SolveError",
    "Status",
    "TrackReport",
    "WeighReport",
    "__version__",
    "handover",
    "pick_and_place",
    "pick_and_track",
    "read_log",
    "read_log_metadata",
    "track",
    "weigh",
]
