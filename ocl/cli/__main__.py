"""``python -m ocl.cli``: the ``ocl`` command."""

import sys

from ocl.cli import main

sys.exit(main())
