"""cranifsm: controller for automatic robotic cranium milling."""

__version__ = "0.1.0"
