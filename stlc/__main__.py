"""``python -m stlc`` runs the command line.

``python -m`` puts the working directory first on ``sys.path``. stlc imports some modules
late (lark's helpers, pickle, ...), and editors start the language server in the user's
workspace, so a file there named like one of them (``interegular.py``) would run instead:
opening a spec would run user code. The entry is dropped once stlc itself is imported, so
``python -m stlc`` finds exactly what the ``stlc`` script finds.
"""

import os
import sys

if sys.path and sys.path[0] in ("", os.getcwd()):
    del sys.path[0]

from stlc.cli import main  # after the path is safe

raise SystemExit(main())
