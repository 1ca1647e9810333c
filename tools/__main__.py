"""``python -m tools`` is the ``alphanav`` command."""

from alphanav.tools.cli import main

raise SystemExit(main())
