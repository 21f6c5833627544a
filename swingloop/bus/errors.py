"""One error hierarchy for the whole project (subclasses of ValueError where it fits)."""

from __future__ import annotations


class SwingloopError(Exception):
    """Root of every error swingloop raises on purpose."""


class ParameterError(SwingloopError, ValueError):
    """A parameter or scenario value is missing, of the wrong type, out of range or inconsistent.

    The message always names the offending key (``section.key``) and value.
    """


class ScenarioError(ParameterError):
    """A scenario file cannot be read or has an unknown section or key."""


class CaseError(SwingloopError, ValueError):
    """A power-system case file (PSS/E RAW or DYR) cannot be read or solved.

    The message names the file and line (``path:line``) and the offending field or model.
    """
