"""``make demo``'s job in its quick configuration: every file it promises, with content."""

import imageio.v2 as imageio
import numpy as np

from ornurse.demo import main


def test_quick_demo_writes_both_videos_the_timeline_the_still_and_the_summary(tmp_path, capsys):
    assert main(["--quick", "--out", str(tmp_path)]) == 0
    for name in ("proactive.mp4", "reactive.mp4"):
        with imageio.get_reader(tmp_path / name) as reader:
            assert reader.count_frames() > 50  # 3 requests at 10 frames/s last well over 5 s
    still = imageio.imread(tmp_path / "still.png")
    assert still.shape == (360, 480, 3) and np.std(still) > 5
    assert imageio.imread(tmp_path / "timeline.png").shape[0] > 400
    summary = (tmp_path / "summary.md").read_text()
    rows = [line for line in summary.splitlines() if line.startswith(("| proactive", "| reactive"))]
    assert len(rows) == 2 and all(row.split("|")[2].strip() == "3" for row in rows)  # 3 requests each
    assert "| proactive" in capsys.readouterr().out
