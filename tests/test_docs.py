"""The user documents stay true: their code runs, their links and paths exist, the
configuration reference is the code's, and they hold no measurement history.

A Python block that cannot run here is marked by a line ``<!-- skip-test: reason -->``
right above it; the reason is required.
"""

from __future__ import annotations

import importlib.util
import os
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
USER_DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RESULTS = sorted((ROOT / "docs" / "results").glob("*.md"))
_REPO_PATH = r"`((?:swqp|docs|examples|benchmarks|scenarios|robots|tests|tools)/[\w./-]+)`"
_HISTORY = r"/tmp/|\bsession\b|\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b"
_BLOCK = re.compile(r"(?:<!-- skip-test: (?P<skip>[^>]*?) -->\n)?```python\n(?P<code>.*?)```", re.S)


def _blocks() -> list:
    params = []
    for doc in USER_DOCS:
        for k, match in enumerate(_BLOCK.finditer(doc.read_text(encoding="utf-8"))):
            marks = [pytest.mark.skip(reason=match["skip"])] if match["skip"] is not None else []
            rel = doc.relative_to(ROOT)
            params.append(pytest.param(doc, match["code"], id=f"{rel}:{k}", marks=marks))
    return params


@pytest.mark.parametrize(("doc", "code"), _blocks())
def test_every_python_block_runs_as_written(doc: Path, code: str, monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)  # the documents' paths are relative to the repository
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__doc_block__"}
    exec(compile(code, str(doc), "exec"), namespace)  # noqa: S102


def test_the_readme_quick_start_gives_a_finite_command_inside_the_limits():
    code = _BLOCK.search((ROOT / "README.md").read_text(encoding="utf-8"))["code"]
    namespace: dict = {}
    exec(compile(code, "README quick start", "exec"), namespace)  # noqa: S102
    cmd, robot = namespace["cmd"], namespace["robot"]
    assert cmd.qdot.shape == (7,) and np.all(np.isfinite(cmd.qdot))
    assert np.all(np.abs(cmd.qdot) <= robot.v_max + 1e-12)
    assert "internal_error" not in cmd.flags and "solver_failure" not in cmd.flags


def test_the_readme_is_short_and_names_the_two_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    commands = re.findall(r"```bash\n(.*?)```", text, re.S)[:2]
    assert "pip install -e ." in commands[0] and "examples/wall.py --viewer none" in commands[0]
    assert 'pip install -e ".[dev]"' in commands[1] and "pytest" in commands[1]


def test_the_ci_script_runs_the_readmes_install_and_test_commands():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    second = re.findall(r"```bash\n(.*?)```", text, re.S)[1]
    for step in second.split("&&")[2:]:  # after the venv's creation and activation
        assert step.strip() in ci, f"README's test command step {step.strip()!r} not in .ci/run"


def test_the_config_reference_is_what_its_generator_writes():
    spec = importlib.util.spec_from_file_location("gen", ROOT / "tools" / "gen_config_doc.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    written = (ROOT / "docs" / "config.md").read_text(encoding="utf-8")
    assert written == gen.render(), "docs/config.md is stale: run python tools/gen_config_doc.py"


def test_every_link_and_repository_path_in_the_documents_exists():
    missing = []
    for doc in [*USER_DOCS, *RESULTS, ROOT / "benchmarks" / "README.md"]:
        text = doc.read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" not in target and not (doc.parent / target).exists():
                missing.append(f"{doc.relative_to(ROOT)}: link {target}")
        for path in re.findall(_REPO_PATH, text):
            if not (ROOT / path).exists():
                missing.append(f"{doc.relative_to(ROOT)}: path {path}")
    assert not missing, "\n".join(missing)


def test_user_documents_hold_no_measurement_history():
    """No commit hashes, /tmp paths or sessions in user documents (the written reports
    in docs/results/ carry the commit they measured, by design)."""
    bad = []
    for doc in USER_DOCS:
        for n, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(_HISTORY, line):
                bad.append(f"{doc.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_the_code_cites_only_documents_in_the_repository():
    """The design of record is docs/design.md; nothing cites a design file outside."""
    bad = []
    for folder in ("swqp", "tests", "examples", "benchmarks", "tools"):
        for path in (ROOT / folder).rglob("*.py"):
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if re.search(r"\bDES" + r"IGN\b", line):
                    bad.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
                for doc in re.findall(r"docs/[\w/.-]+\.md", line):
                    if not (ROOT / doc).exists():
                        bad.append(f"{path.relative_to(ROOT)}:{n}: {doc} does not exist")
    assert not bad, "\n".join(bad)


def test_the_scenario_format_in_the_documents_is_read_as_documented(tmp_path):
    import swqp

    text = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    example = re.search(r"```toml\n(.*?)```", text, re.S)[1]
    path = tmp_path / "example.toml"
    path.write_text(example, encoding="utf-8")
    scenario = swqp.load_scenario(path)
    assert scenario.name == "wall" and len(scenario.obstacles) == 1
    obstacle, motion = scenario.obstacles[0]
    assert isinstance(obstacle, swqp.Sphere) and isinstance(motion, swqp.SinusoidalMotion)


@pytest.mark.skipif(os.name != "posix", reason="the reports' machine line reads /proc")
def test_a_written_report_says_when_where_how_and_on_which_commit(tmp_path):
    from swqp.reporting import write_markdown

    path = write_markdown(tmp_path / "r.md", "A table", "a  b\n1  2\n", "notes")
    text = path.read_text(encoding="utf-8")
    assert text.startswith("## A table\n")
    assert re.search(r"Measured \d{4}-\d\d-\d\d \d\d:\d\d UTC with `.+` on (commit|swqp) ", text)
    assert "cores" in text and "```text\na  b\n1  2\n```" in text
    assert text.rstrip().endswith("notes")
