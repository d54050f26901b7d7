"""The README's Python examples run as written (on a small corpus where they read one)."""

import re
from pathlib import Path

import pytest

from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from ttsnet.corpus import save_corpus

README = Path(__file__).resolve().parents[2] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_python_examples():
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("code", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_readme_example_runs_as_written(code, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    save_corpus(SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1, seed=5)).corpus(),
                tmp_path / "data" / "synth")
    exec(compile(code, str(README), "exec"), {"__name__": "__readme__"})
