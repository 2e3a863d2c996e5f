"""Bad input raises `telemark.TelemarkError` (a ValueError) with the CLI's message: the file,
line and column for a file, the row index (0-based position) and column for a table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import DATE

import telemark
from telemark import TelemarkError


@pytest.fixture(scope="module")
def table(left):
    return pd.read_csv(left.recording)


def message(call) -> str:
    with pytest.raises(TelemarkError) as e:
        call()
    return str(e.value)


def cli_message(cli, *args) -> str:
    done = cli(*args, check=False)
    assert done.returncode == 1
    return done.stderr.strip().removeprefix("error: ")


def test_the_error_is_a_value_error():
    assert issubclass(TelemarkError, ValueError)


def test_a_file_error_is_the_clis_message(cli, table, camp, tmp_path):
    bad = table.copy()
    bad.loc[5, "mag_x"] = np.nan  # line 7 of the file: the header is line 1, row 0 line 2
    path = tmp_path / "bad.csv"
    bad.to_csv(path, index=False, na_rep="NaN")
    got = message(lambda: telemark.estimate(path, hill=camp.hill, date=DATE))
    assert got == cli_message(cli, "estimate", path, "--hill", camp.hill, "--date", DATE, "--out", tmp_path / "o")
    assert got.startswith(f"{path}:7: column `mag_x`: `NaN` is not a finite number")


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_a_non_finite_value_in_a_table_names_its_row_and_column(table, camp, value):
    bad = table.copy()
    bad.loc[5, "gyro_y"] = value
    got = message(lambda: telemark.estimate(bad, hill=camp.hill, date=DATE))
    shown = "NaN" if np.isnan(value) else "inf"
    assert got == (
        f"DataFrame row 5: column `gyro_y`: `{shown}` is not a finite number "
        "(NaN and infinity are not allowed)"
    )
    as_dict = {c: bad[c].to_numpy() for c in bad.columns}
    assert message(lambda: telemark.estimate(as_dict, hill=camp.hill, date=DATE)) == got.replace(
        "DataFrame", "dict", 1
    )


def test_text_in_a_number_column(table, camp):
    bad = table.astype({"acc_z": object})
    bad.loc[3, "acc_z"] = "9,81"
    got = message(lambda: telemark.estimate(bad, hill=camp.hill, date=DATE))
    assert got.startswith("DataFrame row 3: column `acc_z`: `9,81` is not a number"), got


def test_a_missing_or_misspelt_column(table, camp):
    got = message(lambda: telemark.estimate(table.drop(columns=["gyro_y"]), hill=camp.hill, date=DATE))
    assert got.startswith("DataFrame: missing column `gyro_y`; the header has: `time_s,gyro_x,gyro_z"), got
    misspelt = table.rename(columns={"mag_z": "magz"})
    got = message(lambda: telemark.estimate(misspelt, hill=camp.hill, date=DATE))
    assert got.startswith("DataFrame: missing column `mag_z` (did you mean `magz`?)"), got


def test_time_that_goes_back_names_its_row(table, camp):
    bad = table.copy()
    bad.loc[10, "time_s"] = bad.loc[8, "time_s"]
    got = message(lambda: telemark.estimate(bad, hill=camp.hill, date=DATE))
    assert got.startswith("DataFrame row 10: column `time_s`: 0.08 s does not come after"), got


def test_wrong_units(cli, left, table, camp, tmp_path):
    got = message(lambda: telemark.estimate(table, hill=camp.hill, date=DATE, mag_unit="nT"))
    assert got.startswith("DataFrame: columns `mag_x,mag_y,mag_z`: median norm"), got
    assert got.endswith("they look like uT given as nT; use --mag-unit uT"), got
    # A unit or axes telemark does not take: the CLI's message, before anything is read.
    for option, value, expected in [
        ("gyro_unit", "rpm", "expected rad/s or deg/s"),
        ("acc_unit", "G", "expected m/s^2, g or mg"),
        ("axes", "y,x,z", "a mirror, not a rotation"),
    ]:
        got = message(lambda: telemark.estimate(left.recording, hill=camp.hill, date=DATE, **{option: value}))
        assert got == cli_message(
            cli, "estimate", left.recording, "--hill", camp.hill, "--date", DATE,
            "--" + option.replace("_", "-"), value, "--out", tmp_path / "o",
        )  # fmt: skip
        assert expected in got, got


def test_option_mistakes(left, camp):
    assert message(lambda: telemark.estimate(left.recording, hill=camp.hill)) == (
        "--date is needed with --hill, for the World Magnetic Model"
    )
    assert "--phases, --date, --mag-ref-ut and --bounds belong to a jump" in message(
        lambda: telemark.estimate(left.recording, date=DATE)
    )
    assert "unknown cost `best`" in message(
        lambda: telemark.estimate(left.recording, hill=camp.hill, date=DATE, cost="best")
    )
    assert "expected NAME=LO:HI" in message(
        lambda: telemark.estimate(left.recording, hill=camp.hill, date=DATE, bounds=["speed=1:2"])
    )
    with pytest.raises(TypeError, match="unknown option"):
        telemark.estimate(left.recording, hill=camp.hill, date=DATE, gyro_units="deg/s")
    with pytest.raises(TypeError, match="expected a path, a pandas DataFrame"):
        telemark.estimate(np.zeros((60, 10)), hill=camp.hill, date=DATE)


def test_a_missing_file(tmp_path, camp):
    got = message(lambda: telemark.estimate(tmp_path / "nope.csv", hill=camp.hill, date=DATE))
    assert got == f"{tmp_path / 'nope.csv'}: no such file"
