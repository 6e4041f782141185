"""Write docs/config.md from :class:`swqp.ControllerConfig` (its fields, defaults and
docstring), so that the reference cannot drift from the code.

Run ``python tools/gen_config_doc.py`` after changing a field; tests/test_docs.py fails
while docs/config.md differs from what this writes.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import numpy as np

from swqp import ControllerConfig

TARGET = Path(__file__).resolve().parents[1] / "docs" / "config.md"

HEADER = """# `ControllerConfig`: every field

`swqp.ControllerConfig` holds every tunable of `swqp.Controller` (a frozen
dataclass; `config.with_(field=value)` or `dataclasses.replace` makes a changed
copy, and every value is checked when the config is made). The defaults are used
for every scenario, campaign and benchmark in this repository; nothing is tuned per
scenario. Lengths are in m, times in s, angles in rad, speeds in m/s or rad/s.

This page is written by `python tools/gen_config_doc.py` from the class's fields
and docstring.

```python
import swqp

config = swqp.ControllerConfig(margin_m=0.08, link_clearance_m=0.03)
ctrl = swqp.Controller(swqp.Panda(), mode="starworld", config=config)
```

| field | default | meaning |
|---|---|---|
"""


def attribute_texts(doc: str) -> dict[str, str]:
    """``name: text`` entries of the docstring's ``Attributes:`` section, joined."""
    section = doc.split("Attributes:", 1)[1]
    entries: dict[str, str] = {}
    name = None
    for line in section.splitlines():
        match = re.match(r"^ {8}(\w+): ?(.*)$", line)
        if match:
            name = match[1]
            entries[name] = match[2].strip()
        elif name is not None and line.strip():
            entries[name] += " " + line.strip()
    return entries


def default_text(value: object) -> str:
    if isinstance(value, np.ndarray):
        return "`[" + ", ".join(f"{v:g}" for v in value) + "]`"
    return f"`{value!r}`"


def render() -> str:
    texts = attribute_texts(ControllerConfig.__doc__ or "")
    default = ControllerConfig()
    rows = []
    for field in dataclasses.fields(ControllerConfig):
        text = texts.get(field.name)
        if text is None:
            raise SystemExit(f"ControllerConfig.{field.name} has no entry in its docstring")
        text = text.replace("|", "\\|").replace(":attr:", "").replace(":meth:", "")
        text = text.replace(":class:", "").replace(":data:", "").replace(":func:", "")
        text = re.sub(r"``([^`]+)``", r"`\1`", text)
        value = default_text(getattr(default, field.name))
        rows.append(f"| `{field.name}` | {value} | {text} |")
    return HEADER + "\n".join(rows) + "\n"


if __name__ == "__main__":
    TARGET.write_text(render(), encoding="utf-8")
    print(f"wrote {TARGET}", file=sys.stderr)
