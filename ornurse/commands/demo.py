"""``ornurse demo``: the main job, the proactive nurse against the reactive one (``make demo``)."""

from __future__ import annotations

from ornurse.commands import help_text


def register(subparsers) -> None:
    from ornurse import demo

    p = subparsers.add_parser("demo", help="run the demo: one procedure, proactive vs reactive",
                              description=help_text(demo.__doc__))
    demo.add_arguments(p)
