"""The README's Python snippet runs and prints what it claims."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_snippet_prints_its_results() -> None:
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S)
    assert code is not None
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code.group(1), str(README), "exec"), {})
    lines = out.getvalue().splitlines()
    assert len(lines) == 4 and lines[0].startswith("x_next =")
    rms = [float(m) for m in re.findall(r"rms=([0-9.]+) mm", out.getvalue())]
    # the numbers the README states next to the two runs: 22.2 mm and 26.5 mm
    assert rms == [22.2, 26.5], lines
