"""The result classes: what the native layer returns, as pandas tables and attributes."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ._telemark import ATTITUDE_COLUMNS

#: The columns of :attr:`Estimate.parameters`, as each entry of params.json's ``parameters``.
PARAMETER_COLUMNS = ["name", "unit", "value", "std", "rel_std"]

#: The columns of :attr:`Estimate.consistency`, as each class of params.json's ``consistency``.
CONSISTENCY_COLUMNS = ["class", "samples", "degrees_of_freedom", "mean", "lower", "upper", "within"]


def read_csv_exactly(path):
    """A CSV as a DataFrame, every number parsed to the nearest float (pandas ≥ 3 does so by
    default; older versions only with ``float_precision="round_trip"``)."""
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path)
    return pd.read_csv(path, float_precision="round_trip")


def _table(rows, columns):
    """A DataFrame of dicts, ``None`` as NaN for the numeric columns (JSON's ``null``)."""
    return pd.DataFrame([{c: r.get(c) for c in columns} for r in rows], columns=columns)


class Estimate:
    """One jump's (or one orientation) estimate, as the CLI writes it.

    Attributes
    ----------
    attitude : pandas.DataFrame
        ``attitude.csv``: per recorded sample ``time_s``, roll, pitch, yaw and their achievable
        1σ in degrees, and the quaternion ``q_w..q_z`` (unrounded; the file prints 9 decimals).
    parameters : pandas.DataFrame
        ``params.json``'s parameters: ``name, unit, value, std, rel_std`` (NaN where the
        Cramér-Rao bound does not exist).
    converged : bool
    status : str
        ``ok`` or ``not converged``.
    log : list of str
        The run's notes: warnings, then the iteration log.
    consistency : pandas.DataFrame
        Per noise class (and ``pseudo attitude``) the normalised innovation squared per degree
        of freedom against its band; :attr:`consistent` says whether every class lies within.
    params : dict
        The whole ``params.json``.
    number, count, takeoff_s
        Which jump of the recording this is, of how many, and its take-off time (s; ``None``
        for an orientation estimate).
    out : pathlib.Path or None
        Where the files were kept (``out=`` of :func:`telemark.estimate`).
    """

    def __init__(self, params, attitude, *, number=1, count=1, takeoff_s=None, out=None):
        self.params = params
        self.attitude = attitude
        self.number = number
        self.count = count
        self.takeoff_s = takeoff_s
        self.out = out

    @classmethod
    def _from_native(cls, jump):
        if jump["error"] is not None:
            return None
        attitude = pd.DataFrame(jump["attitude"], columns=list(ATTITUDE_COLUMNS))
        out = Path(jump["out"]) if jump["out"] is not None else None
        return cls(
            json.loads(jump["params"]),
            attitude,
            number=jump["number"],
            count=jump["count"],
            takeoff_s=jump["takeoff_s"],
            out=out,
        )

    @property
    def parameters(self):
        return _table(self.params["parameters"], PARAMETER_COLUMNS)

    @property
    def converged(self):
        return bool(self.params["converged"])

    @property
    def status(self):
        return "ok" if self.converged else "not converged"

    @property
    def iterations(self):
        return self.params["iterations"]

    @property
    def log(self):
        return list(self.params["log"])

    @property
    def consistency(self):
        report = self.params["consistency"]
        classes = list(report["classes"])
        if report.get("pseudo_attitude"):
            classes.append(dict(report["pseudo_attitude"], **{"class": "pseudo attitude"}))
        return _table(classes, CONSISTENCY_COLUMNS)

    @property
    def consistent(self):
        return bool(self.params["consistency"]["within"])

    def plot(self, fig=None):
        """The panels of report.svg that the results hold: (a) the angles with ±1σ and the
        take-off, (d) the Cramér-Rao σ of the parameters (degrees for the initial attitude,
        relative for the sensor parameters), (f) the consistency check. Needs matplotlib (``pip install
        telemark[plot]``). Returns the figure."""
        from ._plot import plot_estimate

        return plot_estimate(self, fig)

    def __repr__(self):
        where = f"jump {self.number} of {self.count}, " if self.count > 1 else ""
        return (
            f"<telemark.Estimate {where}{self.status} after {self.iterations} iterations, "
            f"{len(self.attitude)} samples>"
        )


class Phases:
    """The phases detected for one jump, as ``telemark phases`` prints them.

    Attributes
    ----------
    phases : dict
        The phases file's fields (seconds on the recording's time axis).
    toml : str
        The phases file; :meth:`write` saves it for ``estimate(..., phases=...)``.
    samples : range
        The jump's samples in the recording.
    notes : list of str
        What was detected, then the detector's warnings.
    """

    def __init__(self, phases, toml, samples, notes):
        self.phases = phases
        self.toml = toml
        self.samples = samples
        self.notes = notes

    @classmethod
    def _from_native(cls, p):
        start, end = p["samples"]
        return cls(json.loads(p["phases"]), p["toml"], range(start, end), list(p["notes"]))

    def write(self, path):
        """Write the phases file to ``path``."""
        Path(path).write_text(self.toml, encoding="utf-8")

    def __getitem__(self, key):
        return self.phases[key]

    def __repr__(self):
        return f"<telemark.Phases samples {self.samples.start}-{self.samples.stop - 1}, take-off {self.phases.get('takeoff')} s>"


class Camp:
    """A simulated camp: :attr:`manifest` (``camp.toml``, for :func:`telemark.batch`),
    :attr:`hill` (``hill.toml``) and :attr:`recordings`, a DataFrame with per recording its
    ``id``, ``recording``, ``phases`` (``None`` for a session recording), ``truth_parameters``
    and ``truth_attitude`` paths."""

    def __init__(self, out, recordings):
        self.out = out
        self.manifest = out / "camp.toml"
        self.hill = out / "hill.toml"
        self.recordings = recordings

    @classmethod
    def _from_native(cls, out, written):
        rows = []
        for w in written:
            recording = Path(w["recording"])
            phases = recording.with_name(f"{w['id']}.phases.toml")
            rows.append(
                {
                    "id": w["id"],
                    "recording": recording,
                    "phases": phases if phases.is_file() else None,
                    "truth_parameters": Path(w["truth_parameters"]),
                    "truth_attitude": Path(w["truth_attitude"]),
                }
            )
        return cls(out, pd.DataFrame(rows))

    def __repr__(self):
        return f"<telemark.Camp {len(self.recordings)} recordings in {self.out}>"


class Batch:
    """What :func:`telemark.batch` did: :attr:`summary` (``summary.csv`` as a DataFrame),
    :attr:`summary_path`, the counts :attr:`ok`, :attr:`not_converged`, :attr:`failed`,
    :attr:`skipped` (by ``resume``) and :attr:`recordings`, and :attr:`report` (the camp
    report's path with ``report=True``)."""

    def __init__(self, done):
        self.summary_path = Path(done["summary"])
        self.recordings = done["recordings"]
        self.skipped = done["skipped"]
        self.ok = done["ok"]
        self.not_converged = done["not_converged"]
        self.failed = done["failed"]
        self.report = Path(done["report"]) if done["report"] is not None else None

    @classmethod
    def _from_native(cls, done):
        return cls(done)

    @property
    def summary(self):
        return read_csv_exactly(self.summary_path)

    def __repr__(self):
        return (
            f"<telemark.Batch {self.recordings} recordings: {self.ok} ok, "
            f"{self.not_converged} not converged, {self.failed} failed>"
        )
