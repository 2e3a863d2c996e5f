"""`telemark.estimate` equals `telemark estimate` on the same input, to the last printed digit."""

from __future__ import annotations

import csv
import json
import threading

import numpy as np
import pandas as pd
import pytest
from conftest import DATE

import telemark
from telemark._results import read_csv_exactly as read_recording


def assert_attitude_equals_file(attitude: pd.DataFrame, path):
    """Every value printed as the file prints it: the angles, σ and time in Rust's shortest
    round-trip form (so equal as floats), the quaternion to 9 decimals."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == list(attitude.columns)
    assert len(rows) - 1 == len(attitude)
    values = attitude.to_numpy()
    for i, row in enumerate(rows[1:]):
        assert [float(x) for x in row[:7]] == list(values[i, :7]), f"row {i}"
        assert row[7:] == [f"{q:.9f}" for q in values[i, 7:]], f"row {i}"


def without_provenance(params: dict) -> dict:
    return {k: v for k, v in params.items() if k != "provenance"}


@pytest.fixture(scope="module")
def cli_estimate(cli, left, camp, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    cli("estimate", left.recording, "--hill", camp.hill, "--phases", left.phases, "--date", DATE, "--out", out)
    return out


@pytest.fixture(scope="module")
def estimated(left, camp):
    return telemark.estimate(left.recording, hill=camp.hill, phases=left.phases, date=DATE)


def test_a_path_gives_the_cli_files_to_the_last_digit(estimated, cli_estimate):
    assert_attitude_equals_file(estimated.attitude, cli_estimate / "attitude.csv")
    # The whole params.json, provenance included (same inputs, same output files' hashes).
    assert estimated.params == json.loads((cli_estimate / "params.json").read_text())


def test_the_result_attributes(estimated, cli_estimate):
    params = json.loads((cli_estimate / "params.json").read_text())
    p = estimated.parameters
    assert list(p.columns) == ["name", "unit", "value", "std", "rel_std"]
    ski = next(m for m in telemark.models() if m["name"] == "ski_euler")
    initial = ["roll0", "pitch0", "yaw0"]
    assert list(p["name"][:12]) == initial + [q["name"] for q in ski["parameters"]]
    assert p["value"].tolist() == [x["value"] for x in params["parameters"]]
    assert estimated.converged is params["converged"] is True
    assert estimated.status == "ok"
    assert estimated.log == params["log"] and estimated.log
    c = estimated.consistency
    assert c["class"].tolist() == [k["class"] for k in params["consistency"]["classes"]] + [
        "pseudo attitude"
    ]
    assert estimated.consistent == params["consistency"]["within"]
    assert estimated.out is None and estimated.count == 1
    assert estimated.takeoff_s == pytest.approx(7.925, abs=0.05)


@pytest.mark.parametrize("kind", ["DataFrame", "dict"])
def test_a_table_gives_the_same_results_as_the_file(kind, left, camp, estimated):
    df = read_recording(left.recording)
    # Extra columns, of any type, are ignored as in a CSV.
    df["note"] = "x"
    table = df if kind == "DataFrame" else {c: df[c].to_numpy() for c in df.columns}
    e = telemark.estimate(table, hill=camp.hill, phases=left.phases, date=DATE)
    pd.testing.assert_frame_equal(e.attitude, estimated.attitude, check_exact=True)
    assert without_provenance(e.params) == without_provenance(estimated.params)
    assert e.params["provenance"]["inputs"][0]["path"] == kind


def test_options_are_the_clis(cli, left, camp, workdir):
    """Options by the CLI's names, with underscores: the same run as the command line's."""
    options = dict(
        cost="fem",
        noise="fixed",
        gyro_noise={"still": 0.01, "track": 0.05, "flight": 0.02, "ground": 0.08},
        mag_noise=1.2,
        bounds={"gyro_bias_z": (-0.3, 0.3)},
        max_iterations=3,
    )
    e = telemark.estimate(left.recording, hill=camp.hill, phases=left.phases, date=DATE, out="py", **options)
    cli(
        "estimate", left.recording, "--hill", camp.hill, "--phases", left.phases, "--date", DATE,
        "--out", "cli", "--cost", "fem", "--noise", "fixed",
        "--gyro-noise", "still=0.01,track=0.05,flight=0.02,ground=0.08", "--mag-noise", "1.2",
        "--bounds", "gyro_bias_z=-0.3:0.3", "--max-iterations", "3",
    )  # fmt: skip
    assert_attitude_equals_file(e.attitude, workdir / "cli" / "attitude.csv")
    cli_params = json.loads((workdir / "cli" / "params.json").read_text())
    assert e.params == cli_params
    assert (workdir / "py" / "attitude.csv").read_bytes() == (workdir / "cli" / "attitude.csv").read_bytes()
    assert e.out.resolve() == workdir / "py"
    assert e.params["iterations"] <= 3 and e.params["cost_mode"] == "fem"


def test_without_a_hill_the_orientation_is_estimated_as_by_the_cli(cli, left, workdir):
    e = telemark.estimate(left.recording, max_iterations=2)
    cli("estimate", left.recording, "--out", "cli", "--max-iterations", "2")
    assert_attitude_equals_file(e.attitude, workdir / "cli" / "attitude.csv")
    assert e.params == json.loads((workdir / "cli" / "params.json").read_text())


def test_a_session_gives_one_estimate_per_jump(tmp_path):
    camp = telemark.simulate(tmp_path / "sess", athletes=1, session_jumps=2, seed=3)
    rec = camp.recordings.iloc[0]
    assert rec.phases is None
    jumps = telemark.estimate(rec.recording, hill=camp.hill, date=DATE, out=tmp_path / "out")
    assert [j.number for j in jumps] == [1, 2] and all(j.count == 2 for j in jumps)
    assert jumps[0].takeoff_s < jumps[1].takeoff_s
    for j in jumps:
        assert_attitude_equals_file(j.attitude, tmp_path / "out" / f"jump-0{j.number}" / "attitude.csv")
        assert j.attitude["time_s"].iloc[0] >= (0 if j.number == 1 else jumps[0].takeoff_s)


def test_the_gil_is_released_while_estimating(left, camp):
    """A Python thread keeps running while the estimate (about half a second) runs in Rust."""
    ticks, done = [], threading.Event()

    def tick():
        while not done.is_set():
            ticks.append(1)
            done.wait(0.001)

    t = threading.Thread(target=tick)
    t.start()
    before = len(ticks)
    telemark.estimate(left.recording, hill=camp.hill, phases=left.phases, date=DATE)
    during = len(ticks) - before
    done.set()
    t.join()
    assert during > 20, during


def test_plot_draws_the_angles_and_the_sigma(estimated):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    fig = estimated.plot()
    angles, sigma, consistency = fig.axes
    assert len(angles.lines) == 4  # roll, pitch, yaw, take-off
    assert np.array_equal(angles.lines[1].get_ydata(), estimated.attitude["pitch_deg"].to_numpy())
    assert len(sigma.patches) >= 12
    assert [t.get_text() for t in consistency.get_yticklabels()] == estimated.consistency["class"].tolist()
