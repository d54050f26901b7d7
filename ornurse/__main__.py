"""``python -m ornurse`` runs the command line."""

import sys

from ornurse.cli import main

sys.exit(main())
