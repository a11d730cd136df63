import sys

from dnarig.cli import main

sys.exit(main())
