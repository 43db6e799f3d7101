"""``python -m harness.cli``: the ``lfd-arena`` command."""

import sys

from harness.cli import main

sys.exit(main())
