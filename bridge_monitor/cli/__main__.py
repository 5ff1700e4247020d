"""python -m bridge_monitor.cli"""

import sys

from bridge_monitor.cli import main

sys.exit(main())
