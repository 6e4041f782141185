"""The ``swqp`` console script: help, error messages and exit codes, and short real runs."""

from __future__ import annotations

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
    assert "test       raw+qp" in text and "[" in text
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
