"""Thin ``python -m`` shims: a short command name that runs a module elsewhere in the package."""

from __future__ import annotations

import importlib
import sys


def forward(name: str, target: str) -> None:
    """When module ``name`` runs as ``python -m``, run ``target``'s ``main()`` and exit with its code; when it
    is merely imported (documentation, the isolation test) import nothing else."""
    if name == "__main__":
        sys.exit(importlib.import_module(target).main())
