"""``python -m cpidlm.calibrate``: the IDM calibration command on the config machinery of
every command (key=value overrides, one-line errors, the same --help)."""

import subprocess
import sys

import pytest

from cpidlm import calibrate
from cpidlm.physics.calibration import load_parameter_file

SMALL = ["max_units=4", "window=100", "direct_maxfun=20", "slsqp_maxiter=1"]


def test_the_command_calibrates_the_training_split_of_a_data_config(tmp_path, capsys):
    out = tmp_path / "idm.json"
    code = calibrate.main(
        ["data=synthetic", "split=train", *SMALL, f"paths.cache={tmp_path / 'cache'}",
         f"out={out}"]
    )  # fmt: skip
    assert code == 0 and out.exists()
    doc = load_parameter_file(out)
    text = capsys.readouterr().out
    assert "synthetic (train split" in str(doc) and "speed RMSE" in text
    assert doc["global"]["params"]["v0"] > 0


@pytest.mark.parametrize("where", ["below a file", "a folder"])
def test_an_unwritable_out_is_refused_before_calibrating(tmp_path, capsys, monkeypatch, where):
    def no_calibration(*args):
        raise AssertionError("the data was read although out cannot be written")

    monkeypatch.setattr(calibrate, "load_split", no_calibration)
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "idm.json" if where == "below a file" else tmp_path
    with pytest.raises(SystemExit) as exit_:
        calibrate.main(["per_driver=true", f"out={out}"])
    message = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "\n" not in message and message.startswith("error: out: ")
    expected = "is a file, not a folder" if where == "below a file" else "is a folder: give a"
    assert expected in message


def test_the_batched_per_driver_search_refuses_the_options_it_would_ignore(tmp_path, capsys):
    out = tmp_path / "idm.json"
    with pytest.raises(SystemExit) as exit_:
        calibrate.main(["per_driver=true", "direct_maxfun=300", f"out={out}"])
    message = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "\n" not in message and not out.exists()
    assert message.startswith("error: direct_maxfun: ") and "search=sequential" in message
    with pytest.raises(SystemExit):
        calibrate.main(["per_driver=true", "slsqp_maxiter=5", "direct_maxfun=9"])
    assert "direct_maxfun and slsqp_maxiter" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        calibrate.main(["search=grid", f"out={out}"])
    assert "error: search: must be one of batched, sequential" in capsys.readouterr().err


def test_the_physics_module_runs_the_same_command():
    """``python -m cpidlm.physics.calibration`` is the same command, with the same help."""
    helps = [
        subprocess.run(
            [sys.executable, "-m", module, "--help"], capture_output=True, text=True, check=True
        ).stdout
        for module in ("cpidlm.calibrate", "cpidlm.physics.calibration")
    ]
    assert "Config: cpidlm/configs/calibrate.yaml" in helps[0]
    assert helps[0].split("Usage")[1] == helps[1].split("Usage")[1]
