"""``make demo``'s job in its quick configuration: every file it promises, with content; the
trained models come from the cache on a second run."""

import imageio.v2 as imageio
import numpy as np
import pytest

from ornurse.cli import main as cli_main
from ornurse.demo import main


@pytest.mark.slow
def test_quick_demo_writes_both_videos_the_timeline_the_still_and_the_summary(tmp_path, capsys):
    assert main(["--quick", "--out", str(tmp_path)]) == 0
    for name in ("proactive.mp4", "reactive.mp4"):
        with imageio.get_reader(tmp_path / name) as reader:
            assert reader.count_frames() > 25  # 3 requests at 5 frames/s last well over 5 s
    still = imageio.imread(tmp_path / "still.png")
    assert still.shape == (300, 400, 3) and np.std(still) > 5
    assert imageio.imread(tmp_path / "timeline.png").shape[0] > 400
    summary = (tmp_path / "summary.md").read_text()
    rows = [line for line in summary.splitlines() if line.startswith(("| proactive", "| reactive"))]
    assert len(rows) == 2 and all(row.split("|")[2].strip() == "3" for row in rows)  # 3 requests each
    assert "| proactive" in capsys.readouterr().out
    assert len(list((tmp_path / "models").glob("S01-*.joblib"))) == 1
    # The same command again, through the CLI: the models load from the cache, same table.
    assert cli_main(["demo", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "models loaded from the cache" in out
    assert [line for line in out.splitlines() if line.startswith(("| proactive", "| reactive"))] == rows


def test_publish_from_an_install_without_a_checkout_is_refused_before_any_work(
        tmp_path, monkeypatch, capsys):
    import ornurse.demo

    monkeypatch.setattr(ornurse.demo, "__file__", str(tmp_path / "site" / "ornurse" / "demo.py"))
    assert cli_main(["demo", "--quick", "--publish", "--out", str(tmp_path / "out")]) == 2
    assert "has no docs/img or benchmarks/results" in capsys.readouterr().err
    assert not (tmp_path / "out" / "models").exists()  # no training started
