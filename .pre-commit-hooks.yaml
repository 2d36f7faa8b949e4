# pre-commit hooks of cellplan (https://pre-commit.com). In a plant's .pre-commit-config.yaml:
#
#   repos:
#     - repo: <URL of the cellplan repository>
#       rev: <tag or commit>
#       hooks:
#         - id: cellplan-check
#           files: ^cells/.*\.ya?ml$     # where the plant keeps its cell files
#
# The hook checks the changed cell files (schema, limits, zones, and the data files they name).
# A change to a data file alone does not re-check the cells that use it: CI runs
# `cellplan check --format github` over all cell files for that.
- id: cellplan-check
  name: cellplan check (robot cell files)
  description: Schema and semantic checks of cellplan cell files.
  entry: cellplan check
  language: python
  types_or: [yaml, json]
  files: (^|/)cells?/|\.cell\.(ya?ml|json)$
  require_serial: false
