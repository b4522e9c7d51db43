"""Parameter files as QGroundControl and MAVProxy write them."""

from __future__ import annotations

from pathlib import Path

import pytest

from flightkit.param_file import ParamFileError, read_param_file, write_param_file


def test_reads_qgroundcontrols_params_format(tmp_path: Path) -> None:
    path = tmp_path / "vehicle.params"
    path.write_text(
        "# Onboard parameters for Vehicle 1\n#\n# Vehicle-Id Component-Id Name Value Type\n"
        "1\t1\tLMPC_Q_POS_XY\t150.5\t9\n1\t1\tLMPC_HORIZON\t25\t6\n"
    )
    assert read_param_file(path) == {"LMPC_Q_POS_XY": 150.5, "LMPC_HORIZON": 25.0}


def test_reads_mavproxys_name_value_lines(tmp_path: Path) -> None:
    path = tmp_path / "mavproxy.parm"
    path.write_text("NAV_ACC_RAD      0.75  # comment\n\nMPC_XY_VEL_MAX,3\n")
    assert read_param_file(path) == {"NAV_ACC_RAD": 0.75, "MPC_XY_VEL_MAX": 3.0}


def test_written_file_reads_back_with_integers_typed(tmp_path: Path) -> None:
    path = tmp_path / "tuned.params"
    values = {"LMPC_HORIZON": 30, "LMPC_Q_POS_XY": 123.456789}
    write_param_file(path, values, frozenset({"LMPC_HORIZON"}), comment="tuned on seeds 1000-1007")
    text = path.read_text()
    assert text.startswith("# tuned on seeds 1000-1007\n")
    assert "1\t1\tLMPC_HORIZON\t30\t6" in text and "1\t1\tLMPC_Q_POS_XY\t123.456789\t9" in text
    assert read_param_file(path) == values


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("A 1 2\n", "expected 'NAME VALUE'"),
        ("NAV_ACC_RAD fast\n", "'fast' is not a number"),
        ("NAV_ACC_RAD nan\n", "not a finite number"),
        ("NAV_ACC_RAD 1\nNAV_ACC_RAD 2\n", "NAV_ACC_RAD given twice"),
    ],
)
def test_a_bad_line_is_named_with_its_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.params"
    path.write_text(text)
    with pytest.raises(ParamFileError, match=message) as err:
        read_param_file(path)
    assert str(path) in str(err.value)


def test_a_missing_file_is_one_error(tmp_path: Path) -> None:
    with pytest.raises(ParamFileError, match="cannot read"):
        read_param_file(tmp_path / "none.params")
