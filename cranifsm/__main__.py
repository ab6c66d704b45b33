"""``python -m cranifsm`` runs the command line."""

import sys

from cranifsm.cli import main

sys.exit(main())
