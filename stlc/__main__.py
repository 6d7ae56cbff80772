"""``python -m stlc`` runs the command line."""

from stlc.cli import main

raise SystemExit(main())
