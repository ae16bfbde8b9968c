"""``python -m soie`` runs the command line."""

from soie.cli import main

raise SystemExit(main())
