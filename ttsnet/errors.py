"""The project's exceptions: one root, so a caller can catch every user error and nothing else.

Each subclass also derives from :class:`ValueError`, the type scikit-learn and numpy users expect
for bad input, so ``except ValueError`` keeps working. A real bug (an ``IndexError`` deep inside a
kernel, say) is none of these and keeps its traceback in the CLI.
"""

from __future__ import annotations


class OrnurseError(Exception):
    """Root of every error the project raises on purpose (bad input, bad configuration)."""


class ConfigError(OrnurseError, ValueError):
    """A configuration field out of its range or of the wrong type (names the field)."""


class CorpusError(OrnurseError, ValueError):
    """A corpus directory that breaks the documented layout (names the file, line and field)."""


class InputError(OrnurseError, ValueError):
    """An argument of a public function with the wrong shape, dtype, range or NaNs."""
