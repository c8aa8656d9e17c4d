"""``python -m deltakins.cli``: the deltakins command, as ``python -m deltakins``."""
import sys

from . import main

sys.exit(main())
