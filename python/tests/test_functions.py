"""`detect_phases`, `simulate`, `batch`, `models` against the CLI's commands, and the
example notebook executed."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from conftest import DATE

import telemark

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "jump.ipynb"


def test_models_are_the_clis(cli):
    models = telemark.models()
    text = cli("models").stdout
    for m in models:
        assert f"{m['name']}: {m['doc']}" in text
        for p in m["parameters"]:
            assert p["lower"] <= p["initial"] <= p["upper"]
            assert f"    {p['name']:<14} [{p['unit']:>5}]" in text
    ski = next(m for m in models if m["name"] == "ski_euler")
    assert [s["name"] for s in ski["states"]] == ["roll", "pitch", "yaw"]
    # The initial attitude is estimated too, as roll0, pitch0, yaw0 of params.json.
    assert [p["name"] for p in ski["parameters"]][:3] == ["gyro_bias_x", "gyro_bias_y", "gyro_bias_z"]


def test_simulate_writes_the_clis_camp(cli, tmp_path):
    camp = telemark.simulate(tmp_path / "py", athletes=1, jumps=2, seed=5)
    cli("simulate", "--out", tmp_path / "cli", "--athletes", 1, "--jumps", 2, "--seed", 5)
    assert len(camp.recordings) == 4
    assert camp.manifest.is_file() and camp.hill.is_file()
    for r in camp.recordings.itertuples():
        for path in (r.recording, r.phases, r.truth_parameters, r.truth_attitude):
            assert path.read_bytes() == (tmp_path / "cli" / path.name).read_bytes(), path.name
    with pytest.raises(telemark.TelemarkError, match="unknown transition shape"):
        telemark.simulate(tmp_path / "x", transition_shape="loop")


def test_detect_phases_is_the_clis(cli, left, camp, tmp_path):
    found = telemark.detect_phases(left.recording, camp.hill)
    assert len(found) == 1
    (p,) = found
    assert p.toml == cli("phases", left.recording, "--hill", camp.hill).stdout
    assert p.samples == range(0, len(pd.read_csv(left.recording)))
    assert p["takeoff"] == pytest.approx(7.925, abs=0.05)
    assert p.notes[0].startswith("no phases file: phases detected from the recording")
    p.write(tmp_path / "p.phases.toml")
    e = telemark.estimate(left.recording, hill=camp.hill, phases=tmp_path / "p.phases.toml", date=DATE)
    assert e.converged


def test_batch_is_the_clis(cli, camp, tmp_path):
    done = telemark.batch(camp.manifest, tmp_path / "py", jobs=2)
    cli("batch", camp.manifest, "--out", tmp_path / "cli", "--jobs", 2)
    assert (done.recordings, done.ok, done.failed, done.skipped) == (2, 2, 0, 0)
    assert done.summary_path.read_text() == (tmp_path / "cli" / "summary.csv").read_text()
    assert list(done.summary["id"]) == list(camp.recordings["id"])
    for id in camp.recordings["id"]:
        for name in ("attitude.csv", "params.json"):
            py, c = tmp_path / "py" / id / name, tmp_path / "cli" / id / name
            if name == "params.json":
                assert json.loads(py.read_text())["parameters"] == json.loads(c.read_text())["parameters"]
            else:
                assert py.read_bytes() == c.read_bytes()
    again = telemark.batch(camp.manifest, tmp_path / "py", resume=True)
    assert again.skipped == 2
    with pytest.raises(telemark.TelemarkError, match="no such file"):
        telemark.batch(tmp_path / "none.toml", tmp_path / "o")


def test_the_example_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "outputs not stripped"
    nbclient.NotebookClient(nb, timeout=120, resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert any("image/png" in o.get("data", {}) for o in outputs), "no figure drawn"
