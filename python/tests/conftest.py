"""Fixtures: a small simulated camp (fixed seed) and the CLI binary the results are compared with."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

import telemark

REPO = Path(__file__).resolve().parents[2]
DATE = "2026-01-15"


def cli_binary() -> Path:
    """The `telemark` binary of the same source: $TELEMARK_BIN, else the release build in the
    cargo target dir (CARGO_TARGET_DIR or the repository's target/)."""
    if os.environ.get("TELEMARK_BIN"):
        return Path(os.environ["TELEMARK_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "telemark"


@pytest.fixture(scope="session")
def cli():
    binary = cli_binary()
    if not binary.is_file():
        pytest.fail(
            f"{binary} not found: build it with `cargo build --release` (or set TELEMARK_BIN)"
        )

    def run(*args, check=True):
        done = subprocess.run(
            [str(binary), *map(str, args)], capture_output=True, text=True, check=False
        )
        if check and done.returncode != 0:
            raise AssertionError(f"telemark {' '.join(map(str, args))} failed: {done.stderr}")
        return done

    return run


@pytest.fixture(scope="session")
def camp(tmp_path_factory):
    """One athlete, one jump, both skis, seed 3."""
    return telemark.simulate(tmp_path_factory.mktemp("camp"), athletes=1, jumps=1, seed=3)


@pytest.fixture(scope="session")
def left(camp):
    return camp.recordings.iloc[0]


@pytest.fixture()
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def copy_recording(recording: Path, to: Path) -> Path:
    """The recording alone (no truth beside it), so the report does not draw one."""
    to.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copy(recording, to / recording.name))
