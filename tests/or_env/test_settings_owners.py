"""One owner per setting (issue 10): the cue clock and the recognition latency are set once."""

from __future__ import annotations

import ast
from pathlib import Path

OR_ENV = Path(__file__).resolve().parents[2] / "or_env"
CLOCK_NAMES = {"rate_hz", "rate", "fps", "render_fps", "RATE_HZ"}


def _literal_settings(names: set[str], suffix: str = "") -> list[str]:
    """``file name`` of every assignment, field or parameter default in or_env that gives a
    setting named in ``names`` (or ending in ``suffix``) a number literal."""
    found = []
    for path in sorted(OR_ENV.rglob("*.py")):
        tree = ast.parse(path.read_text())
        pairs = []
        for node in ast.walk(tree):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                pairs.append((node.target.id, node.value))
            elif isinstance(node, ast.Assign):
                pairs += [(t.id, node.value) for t in node.targets if isinstance(t, ast.Name)]
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                args = node.args.args + node.args.kwonlyargs
                defaults = [None] * (len(node.args.args) - len(node.args.defaults)) \
                    + list(node.args.defaults) + list(node.args.kw_defaults)
                pairs += [(a.arg, d) for a, d in zip(args, defaults)]
        for name, value in pairs:
            if (name in names or (suffix and name.endswith(suffix))) and isinstance(value, ast.Constant) \
                    and isinstance(value.value, (int, float)) and not isinstance(value.value, bool):
                found.append(f"{path.relative_to(OR_ENV.parent)} {name}")
    return found


def test_the_cue_clock_is_set_only_in_or_env_channels():
    assert _literal_settings(CLOCK_NAMES) == ["or_env/channels.py RATE_HZ"]


def test_the_recognition_latency_is_set_only_in_the_speech_config():
    assert _literal_settings({"latency_s"}, suffix="latency_s") == ["or_env/speech.py latency_s"]
