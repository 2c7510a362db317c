"""The README's "From Python" example runs as written (on a dataset built from samples/)."""

import re
import subprocess
import sys

from conftest import REPO


def test_the_readme_example_runs(uvu_bin, tmp_path):
    text = (REPO / "README.md").read_text()
    section = text[text.index("## From Python") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    run = subprocess.run(
        [str(uvu_bin), "build", "--source", "bvh", "--input", str(REPO / "samples"),
         "--pipeline", str(REPO / "pipelines" / "samples.toml"), "--out", str(tmp_path / "ds")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    code = code.replace('"samples/', f'"{REPO}/samples/')
    run = subprocess.run(
        [sys.executable, "-c", "import matplotlib; matplotlib.use('Agg')\n" + code],
        cwd=tmp_path, capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "hand.png").stat().st_size > 0
