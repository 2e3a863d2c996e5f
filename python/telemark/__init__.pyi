"""Type stubs of the telemark package (see the docstrings in __init__.py and _results.py)."""

import datetime
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, Union

import matplotlib.figure
import numpy.typing as npt
import pandas as pd

PathLike = Union[str, os.PathLike[str]]
Recording = Union[PathLike, pd.DataFrame, Mapping[str, npt.ArrayLike]]
#: One σ, or per noise class (``still``, ``track``, ``flight``, ``ground``), or as the CLI spells it.
Sigma = Union[float, Mapping[str, float], str]

__version__: str
ATTITUDE_COLUMNS: list[str]
ESTIMATE_OPTIONS: tuple[str, ...]

class TelemarkError(ValueError): ...

class Estimate:
    params: dict[str, Any]
    attitude: pd.DataFrame
    number: int
    count: int
    takeoff_s: float | None
    out: Path | None
    @property
    def parameters(self) -> pd.DataFrame: ...
    @property
    def converged(self) -> bool: ...
    @property
    def status(self) -> Literal["ok", "not converged"]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def log(self) -> list[str]: ...
    @property
    def consistency(self) -> pd.DataFrame: ...
    @property
    def consistent(self) -> bool: ...
    def plot(self, fig: matplotlib.figure.Figure | None = None) -> matplotlib.figure.Figure: ...

class Phases:
    phases: dict[str, Any]
    toml: str
    samples: range
    notes: list[str]
    def write(self, path: PathLike) -> None: ...
    def __getitem__(self, key: str) -> Any: ...

class Camp:
    out: Path
    manifest: Path
    hill: Path
    recordings: pd.DataFrame

class Batch:
    summary_path: Path
    recordings: int
    skipped: int
    ok: int
    not_converged: int
    failed: int
    report: Path | None
    @property
    def summary(self) -> pd.DataFrame: ...

def estimate(
    recording: Recording,
    hill: PathLike | None = None,
    phases: PathLike | None = None,
    date: str | datetime.date | None = None,
    model: str | None = None,
    *,
    out: PathLike | None = None,
    cost: Literal["pem", "fem", "paper"] = "pem",
    sensitivities: Literal["analytic", "fd-forward", "fd-central"] = "analytic",
    bounds: Mapping[str, tuple[float, float]] | Iterable[str] | str | None = None,
    gyro_unit: Literal["rad/s", "deg/s"] = "rad/s",
    acc_unit: Literal["m/s^2", "g", "mg"] = "m/s^2",
    mag_unit: Literal["uT", "nT", "mG", "gauss"] = "uT",
    axes: str = "x,y,z",
    max_iterations: int | None = None,
    noise: Literal["estimate", "fixed", "paper"] | None = None,
    gyro_noise: Sigma | None = None,
    mag_noise: Sigma | None = None,
    pseudo_noise_deg: Sigma | None = None,
    mag_ref_ut: Sequence[float] | str | None = None,
    max_gap: float = 0.5,
    correlated_errors: bool = False,
) -> Estimate | list[Estimate]: ...
def detect_phases(
    recording: Recording,
    hill: PathLike,
    *,
    gyro_unit: Literal["rad/s", "deg/s"] | None = None,
    acc_unit: Literal["m/s^2", "g", "mg"] | None = None,
    mag_unit: Literal["uT", "nT", "mG", "gauss"] | None = None,
    axes: str | None = None,
) -> list[Phases]: ...
def simulate(
    out: PathLike,
    *,
    athletes: int = 2,
    jumps: int = 2,
    session_jumps: int | None = None,
    seed: int = 1,
    date: str | datetime.date = "2026-01-15",
    hill: PathLike | None = None,
    transition_shape: Literal["minimum-jerk", "circular-arc", "clothoid", "cubic"] = "minimum-jerk",
    model: str | None = None,
) -> Camp: ...
def batch(
    manifest: PathLike,
    out: PathLike,
    *,
    jobs: int | None = None,
    shard: str | None = None,
    max_iterations: int | None = None,
    model: str | None = None,
    resume: bool = False,
    report: bool = False,
    correlated_errors: bool = False,
) -> Batch: ...
def models() -> list[dict[str, Any]]: ...
