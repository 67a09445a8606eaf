"""The ``drake-dmp`` command: its subcommands, ``python -m drake_dmp``, the scenario wrappers and
the configs shipped in the package."""

import subprocess
import sys
from pathlib import Path

import pytest
from pydrake.common.yaml import yaml_load

from drake_dmp import cli, resources

REPO = Path(__file__).resolve().parents[1]
SUBCOMMANDS = ("reproduce", "own-robot", "iiwa-switching", "hoap3-vision", "iiwa-controller", "config")


def test_the_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert tuple(cli.COMMANDS) == SUBCOMMANDS
    for name in SUBCOMMANDS:
        assert f"\n  {name} " in text


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_each_subcommand_has_its_own_help(name, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main([name, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: drake-dmp {name}")


def test_no_subcommand_or_an_unknown_one_is_a_usage_error(capsys):
    for argv in ([], ["reproduse"]):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(argv)
        assert exit_info.value.code == 2
    assert "invalid choice: 'reproduse'" in capsys.readouterr().err


def test_config_prints_the_shipped_yaml(capsys):
    for name in resources.CONFIG_NAMES:
        text = cli.main(["config", name])
        assert capsys.readouterr().out == text == resources.config_path(name).read_text(encoding="utf-8")
        assert set(yaml_load(data=text)) >= {"quick", "full"}
    with pytest.raises(SystemExit):
        cli.main(["config", "no_such_experiment"])
    assert "invalid choice" in capsys.readouterr().err


def test_python_m_drake_dmp_and_the_scenario_wrappers_are_the_same_command():
    module = subprocess.run([sys.executable, "-m", "drake_dmp", "config", "sim_drake_run"], capture_output=True,
                            text=True, check=True, cwd=REPO / "tests")
    assert module.stdout == resources.config_text("sim_drake_run")
    for script, prog in (("reproduce_paper.py", "reproduce_paper.py"), ("own_robot.py", "own_robot.py")):
        result = subprocess.run([sys.executable, str(REPO / "scenarios" / script), "--help"], capture_output=True,
                                text=True, check=True)
        assert result.stdout.startswith(f"usage: {prog}")


def test_resources_name_what_is_missing():
    with pytest.raises(ValueError, match="no shipped config 'nope'"):
        resources.config_path("nope")
    with pytest.raises(ValueError, match="bare file name"):
        resources.data_path("../setup.py")
    with pytest.raises(FileNotFoundError, match="data/no_such.npz is not in the installed package drake_dmp"):
        resources.data_path("no_such.npz")
    assert (resources.models_dir() / "iiwa14" / "iiwa14.urdf").is_file()
    assert resources.data_path("arm3_demos.npz").is_file()
