"""``python -m cases``: the workbench's command line (:mod:`workbench.cli`; installed as ``demfem``)."""

import sys

from workbench.cli import main

sys.exit(main())
