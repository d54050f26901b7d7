"""The scrub nurse's command set: what a policy may say and the environment's action space means.

``Discrete(FETCH0 + K)`` over the K instrument kinds of the tray, in the tray's order:
0 noop, 1 cancel (put back, go home), 2 prepare (pre-position above the tray), 3 ask the surgeon
"which one?" (the answer comes through the speech recogniser, ``obs["heard"]``), FETCH0 + j fetch
kind j.
"""

NOOP, CANCEL, PREPARE, ASK, FETCH0 = 0, 1, 2, 3, 4


def fetch(kind_index: int) -> int:
    """The action that fetches and presents the instrument kind at ``kind_index``."""
    return FETCH0 + kind_index
