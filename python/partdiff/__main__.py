"""``python -m partdiff`` is the ``partdiff`` command."""

from .cli import main

raise SystemExit(main())
