"""Structured logs (structlog): readable key=value lines on a terminal, JSON lines when asked."""

from __future__ import annotations

import logging
import sys
from typing import Any

import structlog


def configure(json_lines: bool = False, level: int = logging.INFO) -> None:
    """Send structured events to standard error, as JSON lines or coloured console lines."""
    renderer: Any = (
        structlog.processors.JSONRenderer()
        if json_lines
        else structlog.dev.ConsoleRenderer(colors=sys.stderr.isatty())
    )
    structlog.configure(
        processors=[
            structlog.processors.add_log_level,
            structlog.processors.TimeStamper(fmt="iso", utc=True),
            renderer,
        ],
        wrapper_class=structlog.make_filtering_bound_logger(level),
        logger_factory=structlog.PrintLoggerFactory(file=sys.stderr),
        cache_logger_on_first_use=False,
    )


def logger(name: str) -> Any:
    return structlog.get_logger(name)
