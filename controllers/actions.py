"""The scrub nurse's command set: what a policy may say and the environment's action space means.

``Discrete(n_actions(K))`` over the K instrument kinds of the tray, in the tray's order:

- 0 noop; 1 cancel (put back, go home); 2 prepare (pre-position above the tray);
- 3 ask the surgeon "which one?" (the answer comes through the speech recogniser, ``obs["heard"]``);
- 4 present: hand the staged instrument over (from the staging pose, or on arrival there);
- FETCH0 + j fetch kind j and present it;
- FETCH0 + K + j stage kind j: fetch it and hold it at the staging pose near the handover point,
  out of the surgeon's way, until a present (or a fetch of the same kind);
- FETCH0 + 2K + j park kind j: set it down on a free spot of the spare tray beside the handover
  point (from the Mayo tray, or the held one), so that a later fetch of it is short.
"""

NOOP, CANCEL, PREPARE, ASK, PRESENT, FETCH0 = 0, 1, 2, 3, 4, 5


def fetch(kind_index: int) -> int:
    """The action that fetches and presents the instrument kind at ``kind_index``."""
    return FETCH0 + kind_index


def stage(kind_index: int, n_kinds: int) -> int:
    """The action that fetches the kind at ``kind_index`` (of ``n_kinds``) to the staging pose."""
    return FETCH0 + n_kinds + kind_index


def park(kind_index: int, n_kinds: int) -> int:
    """The action that sets the kind at ``kind_index`` (of ``n_kinds``) down on a spare spot."""
    return FETCH0 + 2 * n_kinds + kind_index


def n_actions(n_kinds: int) -> int:
    """Size of the discrete action space for a tray of ``n_kinds`` instrument kinds."""
    return FETCH0 + 3 * n_kinds
