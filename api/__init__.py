"""The cellplan job service (FastAPI): see api/README.md."""
