"""The README's quick-start example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_quick_start_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    namespace: dict = {}
    exec(compile(blocks[0], "README quick start", "exec"), namespace)  # noqa: S102
    cmd = namespace["cmd"]
    assert cmd.qdot.shape == (7,) and np.all(np.isfinite(cmd.qdot))
    assert cmd.status in ("ok", "goal_reached")
