"""The native module (Rust, pyo3); use the functions of the `telemark` package instead."""

from typing import Any

import numpy as np

VERSION: str
ATTITUDE_COLUMNS: list[str]

class TelemarkError(ValueError): ...

def estimate(
    recording: str,
    table: tuple[list[str], list[np.ndarray | list[str]]] | None = None,
    **options: Any,
) -> list[dict[str, Any]]: ...
def detect_phases(
    recording: str,
    table: tuple[list[str], list[np.ndarray | list[str]]] | None = None,
    *,
    hill: str,
    gyro_unit: str | None = None,
    acc_unit: str | None = None,
    mag_unit: str | None = None,
    axes: str | None = None,
) -> list[dict[str, Any]]: ...
def simulate(out: str, **options: Any) -> list[dict[str, Any]]: ...
def batch(manifest: str, out: str, **options: Any) -> dict[str, Any]: ...
def models() -> list[dict[str, Any]]: ...
