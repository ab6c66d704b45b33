"""cranifsm: controller for automatic robotic cranium milling."""

__version__ = "1.0.0"
"""The one place the version is written: ``pyproject.toml`` reads it (``[tool.setuptools.dynamic]``)."""
