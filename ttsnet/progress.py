"""Progress bars that stay quiet in logs.

tqdm redraws by writing a line per update when stderr is not a terminal, so a CI log or
``make demo > log`` fills with thousands of lines. Off a terminal the bar is disabled unless the
caller asks for it explicitly; on a terminal it refreshes at most twice a second.
"""

from __future__ import annotations

import sys


def progress_bar(*, enabled: bool = True, **kwargs):
    """A ``tqdm`` bar, disabled when ``enabled`` is false or stderr is not a terminal."""
    from tqdm.auto import tqdm

    on_terminal = bool(getattr(sys.stderr, "isatty", lambda: False)())
    return tqdm(disable=not (enabled and on_terminal), mininterval=0.5, **kwargs)
