"""``python -m flexred`` is the ``flexred`` command."""

from flexred.reduction.cli import main

raise SystemExit(main())
