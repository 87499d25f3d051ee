"""``python -m ba2c`` runs the ``ba2c`` command."""

import sys

from .cli import main

sys.exit(main())
