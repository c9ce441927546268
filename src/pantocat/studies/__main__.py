"""``python -m pantocat.studies SCENARIO [--out DIR]``."""

import sys

from . import main

sys.exit(main())
