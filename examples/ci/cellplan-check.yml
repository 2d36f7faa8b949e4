# GitHub Actions: check a plant's cell files on every push and pull request.
# Copy to .github/workflows/cellplan-check.yml in the repository that holds the cell files.
# Problems show up as annotations on the lines at fault; the job fails on any error
# (warnings, such as a stale EMI CRC, do not fail it).
name: cellplan check

on:
  push:
  pull_request:

permissions:
  contents: read

jobs:
  check:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
      - name: Install cellplan
        # Where your plant gets cellplan from: a package index, a wheel, or a git URL such as
        # "cellplan @ git+https://github.com/<owner>/cellplan@<tag>". Pin the version.
        env:
          CELLPLAN: ${{ vars.CELLPLAN_PIP_SPEC || 'cellplan' }}
        run: python -m pip install "$CELLPLAN"
      - name: Check cell files
        # Every *.yaml in cells/ (a directory argument checks its *.yaml, *.yml, *.json).
        run: cellplan check --format github cells/
