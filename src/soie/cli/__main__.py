"""``python -m soie.cli`` runs the command line."""

from soie.cli import main

raise SystemExit(main())
