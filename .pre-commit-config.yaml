# pre-commit install: the checks of .ci/run before each commit, with the
# versions the [test] extra pins (pip install '.[test]' first).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: pyink
        name: pyink --check
        entry: pyink --check
        language: system
        types: [python]
      - id: mypy
        name: mypy (hexapod_suite)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
