"""telemark from Python: ski attitude and IMU sensor errors from raw recordings of ski jumps.

Every function runs the library of the ``telemark`` command-line tool, with its option names
(underscores for hyphens), its defaults and its messages, so a result equals the CLI's
``attitude.csv`` and ``params.json`` on the same input. A recording is a path to a CSV (or
``.csv.gz``), a :class:`pandas.DataFrame` or a dict of numpy arrays with the columns
``time_s, gyro_x, gyro_y, gyro_z, acc_x, acc_y, acc_z, mag_x, mag_y, mag_z`` (extra columns
are ignored). Whatever telemark cannot use raises :class:`TelemarkError` with the CLI's
message: the file, line and column, or for a table the row index (0-based position) and
column.
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from . import _telemark
from ._results import Batch, Camp, Estimate, Phases
from ._telemark import ATTITUDE_COLUMNS, TelemarkError

__all__ = [
    "ATTITUDE_COLUMNS",
    "Batch",
    "Camp",
    "Estimate",
    "Phases",
    "TelemarkError",
    "batch",
    "detect_phases",
    "estimate",
    "models",
    "simulate",
]

__version__ = _telemark.VERSION

#: ``estimate``'s options besides the recording, hill, phases, date and model: the CLI's
#: (``--max-iterations`` is ``max_iterations``), each defaulting to the CLI's default.
ESTIMATE_OPTIONS = (
    "cost",
    "sensitivities",
    "bounds",
    "gyro_unit",
    "acc_unit",
    "mag_unit",
    "axes",
    "max_iterations",
    "noise",
    "gyro_noise",
    "mag_noise",
    "pseudo_noise_deg",
    "mag_ref_ut",
    "max_gap",
    "correlated_errors",
)


def _recording(recording):
    """(path or label, None or (names, columns)) for the native layer."""
    if isinstance(recording, (str, os.PathLike)):
        return os.fspath(recording), None
    if isinstance(recording, pd.DataFrame):
        label, items = "DataFrame", [(c, recording[c].to_numpy()) for c in recording.columns]
    elif isinstance(recording, Mapping):
        label, items = "dict", list(recording.items())
    else:
        raise TypeError(
            "recording: expected a path, a pandas DataFrame or a dict of arrays, "
            f"not {type(recording).__name__}"
        )
    names, columns = [], []
    for name, values in items:
        array = np.asarray(values)
        if array.ndim != 1:
            raise TelemarkError(
                f"{label}: column `{name}` has {array.ndim} dimensions; expected one value per sample"
            )
        names.append(str(name))
        if array.dtype.kind in "fiu":
            # Read by the native layer without a copy when already contiguous float64.
            columns.append(np.ascontiguousarray(array, dtype=np.float64))
        else:
            # Text is checked (and refused, for a required column) as a CSV field would be.
            columns.append(["" if v is None else str(v) for v in array])
    return label, (names, columns)


def _per_class(value):
    """A noise σ as the CLI spells it: one value, or per noise class ``still=…,track=…``."""
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return ",".join(f"{k}={float(v)!r}" for k, v in value.items())
    return repr(float(value))


def _options(options):
    unknown = sorted(set(options) - set(ESTIMATE_OPTIONS))
    if unknown:
        raise TypeError(
            f"unknown option(s) {', '.join(unknown)}; estimate takes {', '.join(ESTIMATE_OPTIONS)}"
        )
    o = dict(options)
    bounds = o.get("bounds")
    if isinstance(bounds, Mapping):
        o["bounds"] = [f"{k}={float(lo)!r}:{float(hi)!r}" for k, (lo, hi) in bounds.items()]
    elif isinstance(bounds, str):
        o["bounds"] = bounds.split(",")
    elif bounds is None:
        o.pop("bounds", None)
    else:
        o["bounds"] = list(bounds)
    for key in ("gyro_noise", "mag_noise", "pseudo_noise_deg"):
        if key in o:
            o[key] = _per_class(o[key])
    ref = o.get("mag_ref_ut")
    if ref is not None and not isinstance(ref, str):
        o["mag_ref_ut"] = ",".join(repr(float(v)) for v in ref)
    if o.get("max_gap") is not None:
        o["max_gap"] = float(o["max_gap"])
    if "correlated_errors" in o:
        o["correlated_errors"] = bool(o["correlated_errors"])
    return o


def _text(value):
    if value is None:
        return None
    if isinstance(value, (_dt.date, _dt.datetime)):
        return value.strftime("%Y-%m-%d")
    return os.fspath(value) if isinstance(value, os.PathLike) else str(value)


def estimate(recording, hill=None, phases=None, date=None, model=None, *, out=None, **options):
    """Estimate the attitude and the sensor errors of a recording, as ``telemark estimate``.

    Parameters
    ----------
    recording : path, pandas.DataFrame or dict of arrays
        One ski of one jump (or of a session: several jumps, split when no phases are given).
    hill : str or path, optional
        A catalogue key (``telemark hills``) or a hill TOML. Without it the recording is of any
        9-axis IMU and its orientation relative to north-east-down is estimated (model
        ``imu_9d``), as the CLI does without ``--hill``.
    phases : path, optional
        A phases TOML; without it the phases are detected from the recording.
    date : str or datetime.date, optional
        Date of the jump for the World Magnetic Model; needed with a hill.
    model : str, optional
        The model (``telemark.models()``): ``ski_euler`` with a hill, ``imu_9d`` without.
    out : path, optional
        Also keep the CLI's files (``attitude.csv``, ``params.json``, ``report.svg``) there.
    **options
        The CLI's options with underscores: ``cost`` ("pem"), ``sensitivities`` ("analytic"),
        ``bounds`` ({"gyro_bias_x": (lo, hi)} or ["NAME=LO:HI"]), ``gyro_unit`` ("rad/s"),
        ``acc_unit`` ("m/s^2"), ``mag_unit`` ("uT"), ``axes`` ("x,y,z": the body's
        axes as the file's, "-y,x,z" for a sensor turned by 90° about z), ``max_iterations`` (50), ``noise`` ("estimate"), ``gyro_noise``,
        ``mag_noise``, ``pseudo_noise_deg`` (a value or {class: value}), ``mag_ref_ut``
        ((N, E, D)), ``max_gap`` (0.5 s), ``correlated_errors`` (False; always done without a
        hill).

    Returns
    -------
    Estimate
        For a session recording of several jumps, a list of them in recording order.

    Raises
    ------
    TelemarkError
        With the CLI's message; for a session, if any jump failed (the others are in ``out``).
    """
    path, table = _recording(recording)
    jumps = _telemark.estimate(
        path,
        table,
        hill=_text(hill),
        phases=_text(phases),
        date=_text(date),
        model=model,
        out=_text(out),
        **_options(options),
    )
    results = [Estimate._from_native(j) for j in jumps]
    if len(jumps) == 1:
        return results[0]
    failed = [j["error"] for j in jumps if j["error"] is not None]
    if failed:
        raise TelemarkError(f"{len(failed)} of {len(jumps)} jumps failed: {'; '.join(failed)}")
    return results


def detect_phases(recording, hill, *, gyro_unit=None, acc_unit=None, mag_unit=None, axes=None):
    """The phases the detector finds in a recording, as ``telemark phases``: one
    :class:`Phases` per jump (several for a session recording)."""
    path, table = _recording(recording)
    found = _telemark.detect_phases(
        path,
        table,
        hill=_text(hill),
        gyro_unit=gyro_unit,
        acc_unit=acc_unit,
        mag_unit=mag_unit,
        axes=axes,
    )
    return [Phases._from_native(p) for p in found]


def simulate(
    out,
    *,
    athletes=2,
    jumps=2,
    session_jumps=None,
    seed=1,
    date="2026-01-15",
    hill=None,
    transition_shape="minimum-jerk",
    model=None,
):
    """Write a synthetic camp with known truth into ``out``, as ``telemark simulate``:
    ``hill.toml``, ``camp.toml`` and per recording its CSV, phases (unless ``session_jumps``)
    and truth. Returns a :class:`Camp`."""
    written = _telemark.simulate(
        _text(out),
        athletes=athletes,
        jumps=jumps,
        session_jumps=session_jumps,
        seed=seed,
        date=_text(date),
        hill=_text(hill),
        transition_shape=transition_shape,
        model=model,
    )
    return Camp._from_native(Path(out), written)


def batch(
    manifest,
    out,
    *,
    jobs=None,
    shard=None,
    max_iterations=None,
    model=None,
    resume=False,
    report=False,
    correlated_errors=False,
):
    """Estimate every recording of a camp manifest into ``out/<id>/`` in parallel (in Rust,
    with the GIL released), as ``telemark batch``. A recording that fails is in the summary
    with its message; only a manifest that cannot be used raises. Returns a :class:`Batch`."""
    done = _telemark.batch(
        _text(manifest),
        _text(out),
        jobs=jobs,
        shard=shard,
        max_iterations=max_iterations,
        model=model,
        resume=resume,
        report=report,
        correlated_errors=bool(correlated_errors),
    )
    return Batch._from_native(done)


def models():
    """The compiled models, as ``telemark models``: a list of dicts with ``name``, ``doc``,
    ``states``, ``inputs``, ``outputs``, ``parameters`` (unit, initial guess, bounds) and
    ``constants``."""
    return _telemark.models()
