"""The stlc language server (``stlc lsp``): diagnostics, hover, formatting and navigation.

Only :mod:`stlc.lsp.server` imports pygls (the optional ``lsp`` extra); the analysis behind each
feature (:mod:`stlc.lsp.analysis`, :mod:`stlc.lsp.positions`, :mod:`stlc.lsp.docs`) is plain
Python over the front end, so it is tested without a client and other commands never load pygls.
"""
