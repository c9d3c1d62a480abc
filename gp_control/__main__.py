import sys

from gp_control.cli import main

sys.exit(main())
