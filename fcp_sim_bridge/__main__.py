"""`python -m fcp_sim_bridge`: the bridge node (same as `fcp-sim-bridge`)."""
import sys

from .node import main

sys.exit(main())
