"""``cellplan schema [--out DIR] [--check]``: the JSON Schema of cell files, for editors and CI.

Writes ``DIR/cell.schema.json`` (default ``schemas/``) from the pydantic models. ``--check``
writes nothing and exits 1 when the file there is missing or out of date.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from cellplan import model

SCHEMA_FILE = "cell.schema.json"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("schema", help="write the JSON Schema of cell files",
                              description="Write DIR/cell.schema.json from the cell model.")
    p.add_argument("--out", default="schemas", metavar="DIR", help="directory (default: schemas)")
    p.add_argument("--check", action="store_true",
                   help="do not write; exit 1 if the file is missing or not current")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = Path(args.out) / SCHEMA_FILE
    text = model.dump_schema()
    if args.check:
        current = path.is_file() and path.read_text(encoding="utf-8") == text
        if not current:
            print(f"{path}: not current; run `cellplan schema --out {args.out}`", file=sys.stderr)
            return 1
        print(f"{path}: current")
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8", newline="\n")
    print(f"wrote {path}")
    return 0
