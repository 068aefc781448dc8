"""``python -m orbit_dataset`` runs the ``orbit`` command."""

import sys

from .cli import main

sys.exit(main())
