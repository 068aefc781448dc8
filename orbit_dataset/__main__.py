"""``python -m orbit_dataset`` runs the ``orbit`` command."""

import sys

from orbit_dataset.cli import main

sys.exit(main())
