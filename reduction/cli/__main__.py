import sys

from flexred.reduction.cli import main

sys.exit(main())
