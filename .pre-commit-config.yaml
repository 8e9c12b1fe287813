# the house's checks before each commit (`pre-commit install` once); .ci/run runs the same commands
repos:
  - repo: local
    hooks:
      - id: ruff-format
        name: ruff format
        entry: ruff format --check
        language: system
        types: [python]
      - id: ruff
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: mypy
        name: mypy (src/)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
