"""The command line: both names, user errors in one line, bugs with their traceback, output paths
checked before any work, help text without reST markup, and experiment options from configs."""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import given, strategies as st

from ornurse.cli import main
from ornurse.commands import comma_floats, comma_names, help_text, writable_dir, writable_file
from ornurse.experiments import EXPERIMENTS
from ornurse.experiments.options import add_config_arguments, command_line, config_from_args
from ttsnet.errors import CorpusError


def test_help_lists_every_command_and_shows_no_rest_backticks(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert all(name in out for name in ("corpus", "eval", "objects", "bench", "demo"))
    for command in (["eval", "--help"], ["objects", "--help"], ["bench", "--help"]):
        with pytest.raises(SystemExit):
            main(command)
        assert "``" not in capsys.readouterr().out


def test_a_user_error_is_one_line_on_stderr_with_exit_code_2(tmp_path, capsys):
    assert main(["corpus", "check", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ornurse corpus: error:")


def test_a_bug_keeps_its_traceback(monkeypatch):
    def broken(args):
        raise IndexError("a real bug")

    monkeypatch.setattr("ornurse.commands.corpus._check", broken)  # read when the parser is built
    with pytest.raises(IndexError, match="a real bug"):
        main(["corpus", "check", "x"])


def test_eval_refuses_an_unwritable_output_before_reading_the_corpus(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as done:
        main(["eval", str(tmp_path / "no-corpus"), "--out", str(blocker / "results.json")])
    assert done.value.code == 2
    assert "argument --out" in capsys.readouterr().err


def test_writable_dir_and_writable_file_accept_missing_directories_and_create_none(tmp_path):
    assert writable_dir(str(tmp_path / "a" / "b")) == tmp_path / "a" / "b"
    assert writable_file(str(tmp_path / "c" / "r.json")) == tmp_path / "c" / "r.json"
    assert sorted(tmp_path.iterdir()) == []


def test_a_corpus_make_that_fails_leaves_no_output_directory(tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        main(["corpus", "make", str(tmp_path / "new"), "--subjects", "0"])
    assert done.value.code == 2
    assert "--subjects: expected an integer >= 1, got '0'" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    assert main(["corpus", "make", str(tmp_path / "new"), "--difficulty", "medium"]) != 0
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("make", [writable_dir, writable_file])
def test_output_paths_blocked_by_a_file_are_refused(tmp_path, make):
    (tmp_path / "f").write_text("")
    with pytest.raises(argparse.ArgumentTypeError):
        make(str(tmp_path / "f" / "x"))


@pytest.mark.parametrize("make", [writable_dir, writable_file])
def test_output_paths_through_a_dangling_link_are_refused_before_any_work(tmp_path, make):
    (tmp_path / "out").symlink_to(tmp_path / "nowhere")
    with pytest.raises(argparse.ArgumentTypeError, match="symbolic link to nothing"):
        make(str(tmp_path / "out" / "x"))
    with pytest.raises(argparse.ArgumentTypeError, match="symbolic link to nothing"):
        writable_dir(str(tmp_path / "out"))


def test_writable_file_refuses_a_directory(tmp_path):
    with pytest.raises(argparse.ArgumentTypeError, match="is a directory"):
        writable_file(str(tmp_path))


@given(st.lists(st.text(alphabet="abcxyz_-.0123456789", min_size=1), max_size=6))
def test_comma_names_round_trips_names_and_drops_blanks(names):
    assert comma_names(" , ".join(names) + ", ,") == tuple(names)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=6))
def test_comma_floats_round_trips_numbers(values):
    assert comma_floats(",".join(repr(v) for v in values)) == tuple(values)


def test_comma_floats_names_the_bad_text():
    with pytest.raises(argparse.ArgumentTypeError, match="'0.1,x'"):
        comma_floats("0.1,x")


def test_help_text_drops_double_backticks():
    assert help_text("``ornurse eval`` runs") == "ornurse eval runs"


@dataclass(frozen=True)
class _Config:
    corpus: Path | None = field(default=None, metadata={"help": "corpus"})
    methods: tuple[str, ...] = ("a", "b")
    taus: tuple[float, ...] = (0.1, 1.0)
    quick: bool = False
    jobs: int = 1
    rate: float = 20.0
    hidden: str = field(default="x", metadata={"cli": False})


def _parse(argv):
    parser = argparse.ArgumentParser()
    add_config_arguments(parser, _Config)
    return config_from_args(_Config, parser.parse_args(argv))


def test_a_config_dataclass_is_its_command_line_and_the_command_reproduces_it():
    assert _parse([]) == _Config()
    config = _parse(["--corpus", "d", "--methods", "x,y", "--taus", "0.5", "--quick", "--jobs", "2"])
    assert config == _Config(corpus=Path("d"), methods=("x", "y"), taus=(0.5,), quick=True, jobs=2)
    line = command_line("prog", config)
    assert line == "prog --corpus d --methods x,y --taus 0.5 --quick --jobs 2"
    assert _parse(line.split()[1:]) == config
    assert command_line("prog", _Config()) == "prog"


def test_every_registered_experiment_has_a_config_a_run_and_a_write():
    for name, experiment in EXPERIMENTS.items():
        assert dataclasses.is_dataclass(experiment.config), name
        assert callable(experiment.run) and callable(experiment.write), name


def test_corpus_errors_name_the_file(tmp_path):
    from ttsnet.corpus import load_corpus

    (tmp_path / "meta.json").write_text("{not json")
    with pytest.raises(CorpusError, match="meta.json"):
        load_corpus(tmp_path)


@pytest.mark.parametrize("environ, expected", [
    ({}, "egl"), ({"DISPLAY": ":0"}, None), ({"WAYLAND_DISPLAY": "w"}, None),
    ({"MUJOCO_GL": "osmesa"}, "osmesa")])
def test_commands_render_offscreen_with_egl_on_a_headless_linux_unless_told_otherwise(
        monkeypatch, environ, expected):
    from ornurse.cli import offscreen_gl

    monkeypatch.setattr("sys.platform", "linux")
    offscreen_gl(environ)
    assert environ.get("MUJOCO_GL") == expected


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the EGL fallback is Linux's")
def test_the_cli_chooses_egl_before_its_commands_import_mujoco_so_a_headless_render_works():
    # mujoco reads MUJOCO_GL once, when first imported; registering the demo command imports it
    code = ("from ornurse.cli import main\n"
            "try:\n    main(['demo', '--help'])\nexcept SystemExit:\n    pass\n"
            "import mujoco\n"
            "mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8).close()\n"
            "print('rendered')\n")
    environ = {k: v for k, v in os.environ.items()
               if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    run = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.strip().endswith("rendered"), run.stderr[-500:]


@pytest.mark.parametrize("argv, message", [
    (["bench", "streaming", "--folds", "0"], "argument --folds: expected a number >= 1"),
    (["bench", "streaming", "--hours", "nan"], "argument --hours: expected a number > 0"),
    (["bench", "objects_scaling", "--concentration", "0"], "expected a number > 0"),
    (["bench", "objects_scaling", "--online", "-1"], "expected a number >= 0"),
    (["corpus", "features", "data", "--m", "0"], "argument --m: expected an integer >= 1"),
    (["bench", "objects_scaling", "--seed", "-1"], "argument --seed: expected a number >= 0"),
    (["bench", "calibration", "--trees", "0"], "argument --trees: expected a number >= 1"),
    (["bench", "objects_scaling", "--subjects", "1"], "argument --subjects: expected a number >= 2"),
    (["bench", "eval_scaling", "--folds", "0"], "argument --folds: expected a number >= 1"),
    (["bench", "efficiency", "--seed", "-1"], "argument --seed: expected an integer >= 0"),
    (["bench", "efficiency", "--subjects", ","], "argument --subjects: expected comma-separated"),
    (["corpus", "plot", "data", "--subject", "S01", "--trial", "1", "--out", "trial.txt"],
     "argument --out: trial.txt: expected an image file ending in one of"),
    (["bench", "figures", "--folds", "-1"], "expected a number >= 0"),
    (["bench", "efficiency", "--max-requests", "-1"], "expected an integer >= 1"),
    (["demo", "--requests", "0"], "expected an integer >= 1")])
def test_out_of_range_experiment_options_are_parse_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["bench", "streaming", "--quick", "--folds", "2"],
                                  ["bench", "figures", "--quick", "--presentations", "50"],
                                  ["bench", "efficiency", "--quick", "--presentations", "50"],
                                  ["demo", "--quick", "--requests", "2"]])
def test_an_option_that_quick_sets_given_beside_it_is_an_error_not_ignored(argv, tmp_path,
                                                                              capsys):
    assert main(argv + ["--out", str(tmp_path)]) == 2
    assert "and --quick: --quick sets" in capsys.readouterr().err


def test_a_reader_that_goes_away_mid_output_ends_the_command_quietly(tmp_path):
    import subprocess
    import sys

    script = ("import sys\nfrom ornurse.cli import main\n"
              "from ornurse.commands import corpus\n"
              "corpus._features = lambda args: [print('row', k) for k in range(10**6)] and 0\n"
              "sys.exit(main(['corpus', 'features', 'data']))")
    run = subprocess.run(f"{sys.executable} -c \"{script}\" | head -1", shell=True,
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert run.stdout == "row 0\n" and "Traceback" not in run.stderr, run.stderr


def test_a_demo_subject_the_corpus_lacks_is_refused_before_any_training(tmp_path, capsys):
    assert main(["demo", "--quick", "--subject", "S99", "--out", str(tmp_path / "demo")]) == 2
    assert "--subject 'S99' is not a surgeon of the synthetic corpus" in capsys.readouterr().err
    assert not (tmp_path / "demo").exists()  # nothing trained, nothing written
