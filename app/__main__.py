"""``python -m app``: the ``skylight`` command."""
from app.cli import main

raise SystemExit(main())
