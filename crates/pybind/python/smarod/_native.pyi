"""Type stubs of the native module `smarod._native` (built from crates/pybind/src)."""

import os
from collections.abc import Sequence
from typing import Any, Literal, final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_ArrayLike = npt.ArrayLike
_Motion = Literal["pull_in", "pay_out"]

__all__ = [
    "SolveError",
    "ForwardBatch",
    "ForwardResult",
    "InverseBatch",
    "InverseResult",
    "Robot",
    "Measurement",
    "TrackReport",
    "WeighReport",
    "handover",
    "pick_and_place",
    "pick_and_track",
    "track",
    "weigh",
    "SimPlant",
    "VERSION",
    "MAX_TENSION_N",
    "MAX_LOAD_G",
    "status_codes",
]

VERSION: str
MAX_TENSION_N: float
MAX_LOAD_G: float

def status_codes() -> list[tuple[str, int]]: ...

class SolveError(Exception):
    """The rod model found no solution: not converged, singular Jacobian, unreachable target."""

@final
class ForwardResult:
    @property
    def tip_mm(self) -> _F64: ...
    @property
    def rotation(self) -> _F64: ...
    @property
    def backbone_mm(self) -> _F64: ...
    @property
    def tendon_lengths_mm(self) -> _F64: ...
    @property
    def effective_tensions_n(self) -> _F64: ...
    @property
    def base_moment_nm(self) -> _F64: ...
    @property
    def bend_angle_rad(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def residual(self) -> float: ...

@final
class InverseResult:
    @property
    def tensions_n(self) -> _F64: ...
    @property
    def moment_nm(self) -> _F64: ...
    @property
    def tip_mm(self) -> _F64: ...
    @property
    def rotation(self) -> _F64: ...
    @property
    def backbone_mm(self) -> _F64: ...
    @property
    def reachable(self) -> bool: ...
    @property
    def tension_limited(self) -> bool: ...
    @property
    def distance_mm(self) -> float: ...
    @property
    def bend_angle_rad(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def residual(self) -> float: ...

@final
class ForwardBatch:
    tensions_n: _F64
    tip_mm: _F64
    bend_angle_rad: _F64
    iterations: npt.NDArray[np.uint32]
    residual: _F64
    status: npt.NDArray[np.uint8]
    ok: npt.NDArray[np.bool_]
    errors: dict[int, str]
    rows: int
    def __len__(self) -> int: ...

@final
class InverseBatch:
    tensions_n: _F64
    tip_mm: _F64
    reachable: npt.NDArray[np.bool_]
    tension_limited: npt.NDArray[np.bool_]
    distance_mm: _F64
    iterations: npt.NDArray[np.uint32]
    residual: _F64
    status: npt.NDArray[np.uint8]
    ok: npt.NDArray[np.bool_]
    errors: dict[int, str]
    rows: int
    def __len__(self) -> int: ...

@final
class Robot:
    def __new__(
        cls,
        *,
        length_m: float | None = None,
        radius_m: float | None = None,
        youngs_modulus_pa: float | None = None,
        poisson_ratio: float | None = None,
        density_kg_per_m3: float | None = None,
        tendon_offset_m: float | None = None,
        tendon_angles_deg: Sequence[float] | None = None,
        tendon_model: Literal["section", "tip"] = "section",
        mu: float = 0.0,
        tip_mass_offset_kg: float = 0.0,
        max_tension_n: float = 7.0,
        tolerance: float | None = None,
        max_iterations: int | None = None,
    ) -> Robot: ...
    @staticmethod
    def paper() -> Robot: ...
    def params(self) -> dict[str, object]: ...
    def __reduce__(self) -> tuple[object, tuple[list[float], int, bool]]: ...
    @staticmethod
    def _from_state(state: Sequence[float], max_iterations: int, tip_model: bool) -> Robot: ...
    def __eq__(self, value: object, /) -> bool: ...
    def forward(
        self,
        tensions_n: _ArrayLike,
        load_g: float = 0.0,
        gravity: _ArrayLike | None = None,
        mu: float | None = None,
        motion: _Motion = "pull_in",
    ) -> ForwardResult: ...
    def inverse(
        self,
        target_mm: _ArrayLike,
        load_g: float = 0.0,
        gravity: _ArrayLike | None = None,
        mu: float | None = None,
        pretension_n: float = 0.0,
    ) -> InverseResult: ...
    def forward_batch(
        self,
        tensions_n: _ArrayLike,
        loads_g: float | _ArrayLike | None = None,
        gravity: _ArrayLike | None = None,
        mu: float | None = None,
        motion: _Motion = "pull_in",
        warm_start: bool = False,
    ) -> ForwardBatch: ...
    def inverse_batch(
        self,
        targets_mm: _ArrayLike,
        loads_g: float | _ArrayLike | None = None,
        gravity: _ArrayLike | None = None,
        mu: float | None = None,
        pretension_n: float = 0.0,
        warm_start: bool = False,
    ) -> InverseBatch: ...
    def workspace(
        self,
        grid: int = 25,
        max_tension_n: float = 7.0,
        load_g: float = 0.0,
        gravity: _ArrayLike | None = None,
        mu: float | None = None,
        warm_start: bool = True,
    ) -> ForwardBatch: ...

@final
class Measurement:
    @property
    def time_s(self) -> float: ...
    @property
    def tensions_n(self) -> _F64: ...
    @property
    def status(self) -> int: ...
    @property
    def tracked_tip_mm(self) -> _F64 | None: ...

@final
class SimPlant:
    def __new__(cls, config: str | dict[str, object] | None = None, seed: int = 0) -> SimPlant: ...
    @staticmethod
    def default_config() -> str: ...
    def config(self) -> str: ...
    def step(self, duties: Sequence[float], dt_s: float = 0.02) -> Measurement: ...
    def read(self) -> Measurement: ...
    @property
    def time_s(self) -> float: ...
    def set_load_g(self, load_g: float) -> None: ...
    def set_pump(self, on: bool) -> None: ...
    def tare(self) -> None: ...
    def state(self) -> dict[str, object]: ...

@final
class TrackReport:
    @property
    def status(self) -> str: ...
    @property
    def trajectory(self) -> str: ...
    @property
    def max_error_pct(self) -> float | None: ...
    @property
    def mean_error_pct(self) -> float | None: ...
    @property
    def max_error_est_pct(self) -> float: ...
    @property
    def mean_error_est_pct(self) -> float: ...
    @property
    def points(self) -> int: ...
    @property
    def cycles(self) -> int: ...
    @property
    def plant_time_s(self) -> float: ...
    @property
    def max_tension_error_n(self) -> float: ...
    @property
    def fk_failures(self) -> int: ...
    @property
    def true_load_g(self) -> float: ...
    @property
    def believed_load_g(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def log(self) -> str | None: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class WeighReport:
    @property
    def status(self) -> str: ...
    @property
    def estimated_load_g(self) -> float | None: ...
    @property
    def uncertainty_g(self) -> float | None: ...
    @property
    def error_g(self) -> float | None: ...
    def to_dict(self) -> dict[str, Any]: ...

def track(
    trajectory: str,
    plant_config: dict[str, object] | str | os.PathLike[str] | None = None,
    robot: Robot | None = None,
    seed: int = 0,
    *,
    load_g: float = 0.0,
    assume_load_g: float | None = None,
    adapt: bool = False,
    controller: str = "rbf",
    max_speed_mm_s: float | None = None,
    ease_in_mm: float | None = None,
    corner_dwell_s: float | None = None,
    pretension_n: float | None = None,
    correction: str = "off",
    correction_gain_per_s: float | None = None,
    calibrate: bool = True,
    mu: float | None = None,
    log: str | os.PathLike[str] | None = None,
    shakedown: str = "auto",
    load_profile: str | None = None,
    online_load: bool = False,
    told_load_profile: bool = False,
    spring_stiffness_n_per_m: float | None = None,
) -> TrackReport: ...
def weigh(
    load_g: float | Sequence[float] | None = None,
    plant_config: dict[str, object] | str | os.PathLike[str] | None = None,
    seed: int = 0,
    *,
    settle_s: float | None = None,
    record_s: float | None = None,
    warm_up_s: float | None = None,
    shakedown_g: float | None = None,
    scale_g: Sequence[float] | None = None,
    scale_passes: int | None = None,
    duties: Sequence[float] | None = None,
    bend_n: float | None = None,
    observation: str = "auto",
) -> WeighReport: ...

def pick_and_track(
    trajectory: str = "square",
    object_g: float = 20.0,
    plant_config: dict[str, object] | str | os.PathLike[str] | None = None,
    robot: Robot | None = None,
    seed: int = 0,
    *,
    shakedown: str = "auto",
    load_profile: str | None = None,
    online_load: bool = False,
    told_load_profile: bool = False,
    spring_stiffness_n_per_m: float | None = None,
) -> dict[str, object]: ...

def pick_and_place(
    scene: str | os.PathLike[str],
    seed: int | None = None,
    *,
    max_speed_mm_s: float = 0.8,
) -> dict[str, object]: ...

def handover(
    scene: str | os.PathLike[str],
    seed: int | None = None,
    *,
    max_speed_mm_s: float = 0.8,
) -> dict[str, object]: ...
