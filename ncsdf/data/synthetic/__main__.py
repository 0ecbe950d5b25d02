"""`python -m ncsdf.data.synthetic`: generate (or reuse) a synthetic scene; see cli.py."""

import sys

from ncsdf.data.synthetic.cli import main

sys.exit(main())
