"""The ``swqp`` console script: help, error messages and exit codes, and short real runs."""

from __future__ import annotations

import errno
import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from swqp.cli import main


def _exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse: --help (0) and malformed arguments (2)
        return int(exc.code or 0)


@pytest.mark.parametrize(
    ("argv", "options"),
    [
        ([], ["run", "compare", "campaign", "bench"]),
        (["run"], ["--mode", "--ik", "--viewer", "--out", "--timeout", "--rate", "--json"]),
        (["compare"], ["--scenarios", "--modes", "--ik", "--timeout", "--json"]),
        (
            ["campaign"],
            [
                "--n",
                "--families",
                "--methods",
                "--out",
                "--workers",
                "--resume",
                "--timeout",
                "--backend",
                "--address",
                "cluttered",
                "starworld+qp",
                "Wilson",
            ],
        ),
        (["bench"], ["name", "args"]),
    ],
)
def test_help_explains_every_option(argv: list[str], options: list[str], capsys) -> None:
    assert _exit_code([*argv, "--help"]) == 0
    text = capsys.readouterr().out
    for option in options:
        assert option in text


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["run", "nope"], "valid names: corridor, moderate, overlap, simple, test, wall"),
        (["run", "missing/scene.toml"], "does not exist"),
        (["run", "walls:3"], "valid families: test, overlap"),
        (["campaign", "--families", "test,nope"], "valid families: test, overlap"),
        (["campaign", "--methods", "raw"], "valid methods: raw+qp, raw+apf"),
        (["compare", "--scenarios", "nope"], "valid names"),
        (["bench", "nope"], "unknown benchmark"),
    ],
)
def test_bad_names_are_clear_errors_with_exit_code_1(argv, expected, capsys) -> None:
    assert _exit_code(argv) == 1
    assert expected in capsys.readouterr().err


def test_a_malformed_scenario_file_is_an_error(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("start_q = [0.0\n")
    assert _exit_code(["run", str(bad)]) == 1
    assert "not valid TOML" in capsys.readouterr().err
    bad.write_text("goal = [0.4, 0.0, 0.4]\n")
    assert _exit_code(["run", str(bad)]) == 1
    assert "missing required key 'start_q'" in capsys.readouterr().err


def test_bad_choice_is_an_argparse_error(capsys) -> None:
    assert _exit_code(["run", "test", "--mode", "fast"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_console_script_runs_a_scenario() -> None:
    script = shutil.which("swqp") or str(Path(sys.executable).with_name("swqp"))
    command = [script] if Path(script).exists() else [sys.executable, "-m", "swqp.cli"]
    done = subprocess.run(
        [*command, "run", "test", "--mode", "raw", "--viewer", "none"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "success         yes" in done.stdout


def test_run_a_generated_instance_as_json(tmp_path, capsys) -> None:
    """--json takes a path, as in examples/wall.py; --out DIR writes the same metrics."""
    out, metrics_file = tmp_path / "out", tmp_path / "metrics.json"
    argv = ["run", "overlap:1", "--mode", "raw", "--timeout", "0.5"]
    assert main([*argv, "--json", str(metrics_file), "--out", str(out)]) == 0
    assert "success" in capsys.readouterr().out  # the readable summary
    metrics = json.loads(metrics_file.read_text())
    assert metrics["scenario"] == "overlap-1" and metrics["sim_time"] <= 0.52
    assert json.loads((out / "overlap-1_raw_qp.json").read_text()) == metrics


def test_compare_prints_one_row_per_run(capsys) -> None:
    argv = ["compare", "--scenarios", "test", "wall", "--modes", "raw", "--timeout", "0.3"]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("scenario")
    assert [line.split()[:2] for line in lines[2:]] == [["test", "raw"], ["wall", "raw"]]


def test_campaign_command_prints_the_summary_and_resumes(tmp_path, capsys) -> None:
    out = tmp_path / "c.jsonl"
    argv = ["campaign", "--n", "1", "--families", "test", "--methods", "raw+qp"]
    argv += ["--timeout", "0.3", "--workers", "1", "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "1 episodes (1 run now, 0 already in the file)" in text
    assert any(line.split()[:2] == ["test", "raw+qp"] for line in text.splitlines())
    assert "[" in text
    assert main(argv) == 0
    assert "(0 run now, 1 already in the file)" in capsys.readouterr().out
    assert main([*argv, "--report"]) == 0
    assert "1 episodes in" in capsys.readouterr().out
    assert len(out.read_text().splitlines()) == 1


def test_bench_lists_the_benchmarks(capsys) -> None:
    assert main(["bench"]) == 0
    assert "step" in capsys.readouterr().out


def test_campaign_report_writes_the_success_figure(tmp_path):
    """--figure turns a campaign file into the Wilson-interval bar chart."""
    from swqp.campaign.store import EpisodeStore

    out = tmp_path / "rows.jsonl"
    store = EpisodeStore(out)
    for seed, success in enumerate([True, True, False]):
        store.append(
            {
                "family": "wall",
                "seed": seed,
                "method": "raw+qp",
                "status": "ok",
                "success": success,
                "collision": False,
                "joint_limit_violation": 0.0,
                "path_ratio": 1.2,
                "time_to_goal": 4.0 if success else None,
                "episode_wall_s": 1.0,
            }
        )
    figure = tmp_path / "campaign.png"
    assert main(["campaign", "--out", str(out), "--report", "--figure", str(figure)]) == 0
    assert figure.exists() and figure.stat().st_size > 1000


# ------------------------------------------------------- files, folders, values
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
needs_proc = pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")


def _example(name: str):
    """examples/<name>.py as a module."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _error_line(argv: list[str], capsys, run=main) -> str:
    """The single ``error: ...`` line on stderr of a run that exits with status 1."""
    try:
        code = run(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 1, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if anything is simulated: the problem must be found before."""

    def simulate(*args, **kwargs):
        raise AssertionError("simulated before the bad argument was reported")

    monkeypatch.setattr("swqp.simulation.simulate", simulate)


def _binary(path: Path) -> Path:
    path.write_bytes(b"\x7fELF\x02\x01\x01\x00\x00\x00")  # no newline in it
    return path


def _latin1(path: Path) -> Path:
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    return path


def _folder(path: Path) -> Path:
    path.mkdir()
    return path


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (_binary, "is a binary file, not TOML text"),
        (_latin1, "is not UTF-8 text (byte 0xe9 at offset 11)"),
        (_folder, "is a directory"),
    ],
    ids=["binary", "not-utf8", "directory"],
)
@pytest.mark.parametrize("command", ["swqp run", "examples/wall.py"])
def test_scenario_files_that_are_not_toml_text_are_one_line_errors(
    tmp_path, capsys, make, problem, command
) -> None:
    path = make(tmp_path / "scene.toml")
    if command == "swqp run":
        line = _error_line(["run", str(path)], capsys)
    else:
        line = _error_line(["--scenario", str(path)], capsys, _example("wall").main)
    assert f"scenario file '{path}' {problem}" in line
    assert "generated instance" not in line  # the file exists: the name is not misspelt


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        pytest.param(
            ["run", "test", "--out", "/proc/nope"],
            "cannot create output folder /proc/nope: No such file or directory",
            marks=needs_proc,
            id="run-out-in-proc",
        ),
        pytest.param(
            ["run", "test", "--json", "/proc/nope.json"],
            "cannot write metrics file /proc/nope.json: No such file or directory",
            marks=needs_proc,
            id="run-json-in-proc",
        ),
        pytest.param(
            ["run", "test", "--json", "{tmp}/missing/m.json"],
            "cannot write metrics file {tmp}/missing/m.json: folder {tmp}/missing does not exist",
            id="run-json-missing-folder",
        ),
        pytest.param(
            ["run", "test", "--out", "{tmp}/missing/run"],
            "cannot create output folder {tmp}/missing/run: folder {tmp}/missing does not exist",
            id="run-out-missing-parent",
        ),
        pytest.param(
            ["run", "test", "--json", "{tmp}"],
            "metrics file {tmp} is a directory; give a file path",
            id="run-json-directory",
        ),
        pytest.param(
            ["run", "test", "--out", "{tmp}/file.txt"],
            "output folder {tmp}/file.txt is a file, not a folder",
            id="run-out-file",
        ),
        pytest.param(
            ["run", "test", "--json", "{tmp}/file.txt/m.json"],
            "folder {tmp}/file.txt is not a folder",
            id="run-json-under-a-file",
        ),
        pytest.param(
            ["compare", "--scenarios", "test", "--json", "{tmp}/missing/c.json"],
            "cannot write metrics file {tmp}/missing/c.json: folder {tmp}/missing does not exist",
            id="compare-json-missing-folder",
        ),
        pytest.param(
            ["campaign", "--out", "{tmp}"],
            "campaign file {tmp} is a directory; give a file path",
            id="campaign-out-directory",
        ),
        pytest.param(
            ["campaign", "--out", "/proc/c.jsonl"],
            "cannot write campaign file /proc/c.jsonl: No such file or directory",
            marks=needs_proc,
            id="campaign-out-in-proc",
        ),
        pytest.param(
            ["campaign", "--out", "{tmp}/missing/c.jsonl"],
            "cannot write campaign file {tmp}/missing/c.jsonl: folder {tmp}/missing does not exist",
            id="campaign-out-missing-folder",
        ),
        pytest.param(
            ["campaign", "--out", "{tmp}/c.jsonl", "--csv", "{tmp}/missing/c.csv"],
            "cannot write CSV export {tmp}/missing/c.csv: folder {tmp}/missing does not exist",
            id="campaign-csv-missing-folder",
        ),
        pytest.param(
            ["campaign", "--out", "{tmp}/c.jsonl", "--figure", "{tmp}"],
            "figure {tmp} is a directory; give a file path",
            id="campaign-figure-directory",
        ),
        pytest.param(
            ["campaign", "--out", "{tmp}/c.jsonl", "--figure", "{tmp}/f.xyz"],
            "figure {tmp}/f.xyz: its suffix names no image format matplotlib writes; use one of",
            id="campaign-figure-format",
        ),
        pytest.param(
            ["campaign", "--report", "--out", "{tmp}"],
            "campaign file {tmp} is a directory; give a file path",
            id="campaign-report-directory",
        ),
    ],
)
def test_bad_output_paths_are_one_line_errors_before_any_work(
    tmp_path, capsys, no_simulation, argv, message
) -> None:
    (tmp_path / "file.txt").write_text("not a folder\n")
    argv = [a.format(tmp=tmp_path) for a in argv]
    if argv[0] == "campaign":
        argv += ["--n", "1", "--families", "test", "--methods", "raw+qp", "--workers", "1"]
    line = _error_line(argv, capsys)
    assert message.format(tmp=tmp_path) in line
    assert not (tmp_path / "missing").exists()  # no folder made on the way


def test_campaign_out_dot_is_a_directory_and_leaves_no_lock_beside_it(
    tmp_path, capsys, monkeypatch, no_simulation
) -> None:
    """``--out .`` raised ValueError: PosixPath('.') has an empty name."""
    monkeypatch.chdir(tmp_path)
    line = _error_line(["campaign", "--out", ".", "--n", "1", "--workers", "1"], capsys)
    assert line == "error: campaign file . is a directory; give a file path"
    assert list(tmp_path.parent.glob(f"{tmp_path.name}*.lock")) == []


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\n", "it holds binary data"),
        (
            '{"family": "caf\xe9"}\n'.encode("latin-1"),
            "it is not UTF-8 text (byte 0xe9 at offset 15)",
        ),
        (
            b"# my notes\nsecond line\n",
            "none of its 2 lines is a row (JSON with family, seed and method)",
        ),
        (b"my notes, no newline", "its last line is not the start of a row"),
        (b"\x7fELF\x02\x01\x01\x00\x00\x00", "its last line is not the start of a row"),
    ],
    ids=["binary", "not-utf8", "text", "text-no-newline", "binary-no-newline"],
)
def test_a_file_that_is_not_a_campaign_file_is_refused_and_left_as_it_is(
    tmp_path, capsys, no_simulation, content, problem
) -> None:
    """Before, rows were appended to it, after its last line had been cut off."""
    out = tmp_path / "notes.jsonl"
    out.write_bytes(content)
    argv = ["campaign", "--out", str(out), "--n", "1", "--families", "test"]
    line = _error_line([*argv, "--methods", "raw+qp", "--workers", "1", "--no-progress"], capsys)
    assert f"{out} is not a campaign file: {problem}; give another file" in line
    assert out.read_bytes() == content


def test_default_folders_are_made_in_the_working_directory_only(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    argv = ["campaign", "--n", "0", "--families", "test", "--methods", "raw+qp", "--no-progress"]
    assert main(argv) == 0
    assert (tmp_path / "campaign" / "results.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign"]


OUT_OF_RANGE = [
    (["run", "test", "--rate", "0"], "argument --rate: must be a finite number > 0, got 0"),
    (["run", "test", "--rate", "-5"], "argument --rate: must be a finite number > 0"),
    (["run", "test", "--rate", "inf"], "argument --rate: must be a finite number > 0"),
    (["run", "test", "--rate", "fast"], "argument --rate: expected a number, got 'fast'"),
    (["run", "test", "--timeout", "0"], "argument --timeout: must be a finite number > 0"),
    (["run", "test", "--timeout", "nan"], "argument --timeout: must be a finite number > 0"),
    (["compare", "--timeout", "-1"], "argument --timeout: must be a finite number > 0"),
    (["campaign", "--timeout", "0"], "argument --timeout: must be a finite number > 0"),
    (["campaign", "--workers", "0"], "argument --workers: must be >= 1, got 0"),
    (["campaign", "--n", "-1"], "argument --n: must be >= 0, got -1"),
    (["campaign", "--n", "1.5"], "argument --n: expected an integer, got '1.5'"),
    (["campaign", "--seed-start", "-3"], "argument --seed-start: must be >= 0, got -3"),
]


@pytest.mark.parametrize(
    ("argv", "message"), OUT_OF_RANGE, ids=[" ".join(argv) for argv, _ in OUT_OF_RANGE]
)
def test_out_of_range_values_are_argument_errors(argv, message, capsys, no_simulation) -> None:
    assert _exit_code(argv) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("command", ["swqp run", "examples/wall.py"])
def test_a_rate_above_the_physics_rate_is_an_error_not_1000_hz(command, capsys) -> None:
    if command == "swqp run":
        line = _error_line(["run", "test", "--rate", "3000"], capsys)
    else:
        line = _error_line(["--scenario", "test", "--rate", "3000"], capsys, _example("wall").main)
    assert "control rate 3000 Hz is above the physics rate of 1000 Hz" in line


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--rate", "1e-300"], "control rate 1e-300 Hz is too low for a trial of 60 s"),
        (["--rate", "0.5", "--timeout", "1"], "control rate 0.5 Hz is too low for a trial of 1 s"),
    ],
    ids=["1e-300 Hz", "0.5 Hz for 1 s"],
)
def test_a_control_period_longer_than_the_trial_is_an_error(options, message, capsys) -> None:
    """1e-300 Hz raised ValueError (1e303 substeps); 0.5 Hz simulated 2 s of a 1 s trial."""
    line = _error_line(["run", "test", *options], capsys)
    assert message in line and "is longer than the trial" in line


@pytest.mark.parametrize("rate", ["0", "-1"])
def test_wall_example_rejects_a_rate_it_used_to_replace(rate, capsys, no_simulation) -> None:
    """--rate 0 used to mean the default 100 Hz (``args.rate or ...``)."""
    with pytest.raises(SystemExit) as exc:
        _example("wall").main(["--scenario", "test", "--rate", rate])
    assert exc.value.code == 2
    assert "argument --rate: must be a finite number > 0" in capsys.readouterr().err


def test_wall_example_json_takes_a_path(tmp_path, capsys) -> None:
    out = tmp_path / "wall.json"
    argv = ["--scenario", "test", "--mode", "raw", "--timeout", "0.3", "--json", str(out)]
    assert _example("wall").main(argv) == 0
    assert json.loads(out.read_text())["scenario"] == "test"


def test_run_with_the_video_viewer_prints_where_the_video_went(tmp_path, capsys) -> None:
    pytest.importorskip("imageio_ffmpeg", reason="needs the extra swqp[video]")
    argv = ["run", "test", "--viewer", "video", "--timeout", "0.2", "--out", str(tmp_path)]
    assert main(argv) == 0
    video = tmp_path / "test_starworld_qp.mp4"
    assert f"video           {video}" in capsys.readouterr().out.splitlines()
    assert video.stat().st_size > 0


def test_an_os_error_no_check_foresaw_is_one_error_line(monkeypatch, capsys) -> None:
    def simulate(*args, **kwargs):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr("swqp.simulation.simulate", simulate)
    assert _error_line(["run", "test"], capsys) == "error: [Errno 5] Input/output error"


def test_compile_takes_a_positive_number_of_jobs(capsys) -> None:
    assert main(["compile", "--jobs", "1"]) == 0
    assert "kernels ready" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["compile", "--jobs", "0"])
