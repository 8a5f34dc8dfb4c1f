"""``python -m rodlaw.study`` is the ``rodlaw`` command."""

import sys

from .cli import main

sys.exit(main())
