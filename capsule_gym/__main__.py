"""``python -m capsule_gym``: the same as the ``capsule-gym`` command."""

import sys

from .cli import main

sys.exit(main())
