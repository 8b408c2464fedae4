import sys

from disco_cli import main

sys.exit(main())
