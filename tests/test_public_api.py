"""The package's public surface: complete `__all__`, and `import cellplan` stays cheap."""

from __future__ import annotations

import subprocess
import sys

import cellplan


def test_all_names_exist() -> None:
    for name in cellplan.__all__:
        assert hasattr(cellplan, name), name


def test_import_does_not_load_solvers_or_service() -> None:
    code = (
        "import sys, cellplan, cellplan.plan, cellplan.cli; "
        "heavy = [m for m in ('casadi', 'cvxpy', 'fastapi', 'dask', 'distributed', 'matplotlib') "
        "if m in sys.modules]; print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
