import sys

from disco_ros.cli import main

sys.exit(main())
