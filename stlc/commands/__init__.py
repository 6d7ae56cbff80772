"""One module per CLI command.

Each module defines ``register(subparsers)``, which adds its argparse parser and must import
nothing heavy, and ``run(args) -> int``, which does the work and returns the exit status. The CLI
imports a command module's heavy dependencies only inside ``run``, so ``stlc compile`` and
``stlc monitor`` never load cvxpy or matplotlib.
"""
