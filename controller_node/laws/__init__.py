"""The built-in control laws (registered as entry points in pyproject.toml)."""
