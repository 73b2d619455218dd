"""The README's Python example runs as printed (it is the first thing a user copies)."""
import re
from pathlib import Path

import numpy as np


def test_readme_python_example_runs(capsys):
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "README has no python example"
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)
    # what the example claims in its comments
    assert ns["pose"].markers.shape == (6, 2) and ns["P"].shape == (100, 6, 2)
    assert ns["gait"].ok and len(ns["gait"].deps_deg) == 2
    # symmetric=True: Δε and Δy odd in q2, Δx even
    plus, minus = ns["law"].predict([[80, 0.3], [80, -0.3]])
    np.testing.assert_allclose(minus, plus * np.array([-1, 1, -1]), atol=1e-9)
