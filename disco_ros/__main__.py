"""`python -m disco_ros ...` is the `disco` command (kept for ROS users and scripts that call it so)."""
import sys

from disco_cli import main

sys.exit(main())
