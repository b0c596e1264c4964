"""``python -m lttconvoy_ros.sim``: the same as ``lttconvoy-sim``."""

import sys

from .cli.sim import main

if __name__ == '__main__':
    sys.exit(main())
