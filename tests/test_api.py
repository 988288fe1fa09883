"""The README's Python API example runs as printed and composes correctly: the task map in
the user's own diagram gives the same Gamma as the packaged control diagram's own task map."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _example() -> str:
    text = README.read_text()
    section = text[text.index("## Python API") :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_api_example(capsys):
    namespace: dict = {}
    exec(compile(_example(), "README.md:python-api", "exec"), namespace)
    out = capsys.readouterr().out
    assert "Gamma (w1, w2, d, c, r) at the start:" in out and "GLI per finger curve:" in out
    gamma, system, q0, target = namespace["gamma"], namespace["system"], namespace["q0"], namespace["target"]
    assert gamma.shape == (5,)
    np.testing.assert_allclose(gamma, system.task_coordinates(q0, target), rtol=1e-12, atol=1e-12)
    assert gamma[0] > 0 and gamma[1] > 0  # the start pose is turned so the windings are positive
    assert gamma[3] == 0.0  # 50 cm away: no pair within the 1 cm support of the collision potential
    hyp = namespace["hyp"]
    assert hyp.accepted and len(hyp.gauss_linking) == 2
    printed = re.search(r"GLI per finger curve: \[(.*?)\]", out).group(1).split()
    np.testing.assert_allclose([float(x) for x in printed], hyp.gauss_linking, atol=0.006)
