"""``python -m darkdrawer.cli``: the ``darkdrawer`` command."""

import sys

from darkdrawer.cli import main

sys.exit(main())
