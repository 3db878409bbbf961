"""``python -m ovf_pin.cli``: the ``ovf-pin`` command line."""

import sys

from ovf_pin.cli import main

sys.exit(main())
