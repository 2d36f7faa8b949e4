"""The pieces a plant copies: the pre-commit hook and the GitHub Actions workflow."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import yaml

from cellplan.cli import build_parser

REPO = Path(__file__).resolve().parents[1]


def test_pre_commit_hook_runs_cellplan_check() -> None:
    hooks = yaml.safe_load((REPO / ".pre-commit-hooks.yaml").read_text(encoding="utf-8"))
    (hook,) = hooks
    assert hook["id"] == "cellplan-check" and hook["language"] == "python"
    argv = shlex.split(hook["entry"])
    assert argv[:2] == ["cellplan", "check"]
    build_parser().parse_args([*argv[1:], "cells/a.yaml"])  # a command the CLI accepts
    files = re.compile(hook["files"])
    assert files.search("cells/line1.yaml") and files.search("plant/robot.cell.yml")
    assert not files.search(".github/workflows/ci.yml")


def test_workflow_installs_cellplan_and_annotates() -> None:
    flow = yaml.safe_load((REPO / "examples" / "ci" / "cellplan-check.yml").read_text())
    steps = flow["jobs"]["check"]["steps"]
    runs = [s.get("run", "") for s in steps]
    assert any("pip install" in r for r in runs)
    (check,) = [r for r in runs if r.startswith("cellplan check")]
    args = shlex.split(check)
    assert args[:4] == ["cellplan", "check", "--format", "github"]
    build_parser().parse_args(args[1:])
    triggers = flow.get("on", flow.get(True))  # PyYAML 1.1 reads the key `on` as True
    assert "pull_request" in triggers and "push" in triggers
