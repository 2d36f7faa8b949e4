"""The committed JSON Schema is the one the models generate, and `cellplan schema` writes it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cellplan import model
from cellplan.cli import main

REPO = Path(__file__).resolve().parents[1]
COMMITTED = REPO / "schemas" / "cell.schema.json"


def test_committed_schema_is_current() -> None:
    assert COMMITTED.read_text(encoding="utf-8") == model.dump_schema(), (
        "schemas/cell.schema.json is stale: run `cellplan schema`"
    )


def test_schema_describes_the_cell_file() -> None:
    schema = json.loads(COMMITTED.read_text(encoding="utf-8"))
    assert schema["$schema"].startswith("https://json-schema.org/draft/2020-12")
    assert set(schema["required"]) == {"name", "robots"}
    assert schema["additionalProperties"] is False
    assert {"EmiSource", "Zone", "Robot"} <= set(schema["$defs"])


def test_schema_command_writes_and_checks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s"
    assert main(["schema", "--out", str(out), "--check"]) == 1
    assert main(["schema", "--out", str(out)]) == 0
    assert (out / "cell.schema.json").read_text(encoding="utf-8") == model.dump_schema()
    assert main(["schema", "--out", str(out), "--check"]) == 0
    (out / "cell.schema.json").write_text("{}", encoding="utf-8")
    assert main(["schema", "--out", str(out), "--check"]) == 1
    assert "not current" in capsys.readouterr().err
