# The checks .ci/run makes before the tests, on every commit: `pip install -e ".[lint]" && pre-commit install`.
# The hooks run the ruff and mypy of the environment (the versions the lint extra installs), with the
# settings of pyproject.toml, so a commit is checked exactly as CI checks it.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (jaxwheel/ and examples/typed_api.py, as configured in pyproject.toml)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
