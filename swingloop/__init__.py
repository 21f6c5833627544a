"""swingloop: controller-in-the-loop emulation of power-system transient stability."""

__version__ = "0.1.0"
