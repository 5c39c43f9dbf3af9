"""`python -m rodsde`: the `rodsde` command line."""

import sys

from ._cli import main


sys.exit(main())
