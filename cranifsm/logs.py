"""Structured logs (structlog): readable key=value lines on a terminal, JSON lines when asked.

``configure`` sets where and how lines are rendered. Under ``--realtime`` the lines are not rendered on
the loop's interpreter: ``ship`` replaces the processors with one that hands the event (its method, its
time, its values) to the recording process, which renders it with ``render`` (the same processors, in
the same order, with the time the event was logged at) and writes it (``recording.process``).
"""

from __future__ import annotations

import contextlib
import datetime
import logging
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Final, TextIO

import structlog
from structlog.typing import EventDict, Processor

NS_PER_S: Final = 1_000_000_000
NS_PER_US: Final = 1_000


@dataclass(frozen=True)
class LogFormat:
    """How a line is rendered: JSON lines or console lines, these coloured or not."""

    json_lines: bool = False
    colors: bool = False


_format = LogFormat()


def current_format() -> LogFormat:
    """The format the last ``configure`` set (what ``ship`` hands to the rendering process)."""
    return _format


def renderer(fmt: LogFormat) -> Processor:
    """The last processor of ``fmt``: the line's text from the event."""
    if fmt.json_lines:
        return structlog.processors.JSONRenderer()
    return structlog.dev.ConsoleRenderer(colors=fmt.colors)


def configure(json_lines: bool = False, level: int = logging.INFO, stream: TextIO | None = None) -> None:
    """Send structured events, one line each, to ``stream`` (default: standard error), as JSON lines or
    console lines, coloured only when the stream is a terminal. Operator scripts pass a stream of their
    own (a log file, or their terminal's line sink, so log lines never garble the live status line)."""
    global _format
    out = stream if stream is not None else sys.stderr
    _format = LogFormat(json_lines=json_lines, colors=not json_lines and out.isatty())
    structlog.configure(
        processors=[
            structlog.processors.add_log_level,
            structlog.processors.TimeStamper(fmt="iso", utc=True),
            renderer(_format),
        ],
        wrapper_class=structlog.make_filtering_bound_logger(level),
        logger_factory=structlog.PrintLoggerFactory(file=out),
        cache_logger_on_first_use=False,
    )


def iso_utc(time_ns: int) -> str:
    """``TimeStamper(fmt="iso", utc=True)``'s text for the wall time ``time_ns`` (ns since the epoch):
    microseconds truncated, as ``datetime.now`` takes them from the clock."""
    seconds, rest_ns = divmod(time_ns, NS_PER_S)
    stamp = datetime.datetime.fromtimestamp(seconds, tz=datetime.UTC)
    return stamp.replace(microsecond=rest_ns // NS_PER_US).isoformat().replace("+00:00", "Z")


class Renderer:
    """Renders shipped events as ``configure``'s processors would have, one renderer per format."""

    def __init__(self) -> None:
        self._renderers: dict[LogFormat, Processor] = {}

    def line(self, fmt: LogFormat, method_name: str, time_ns: int, event_dict: EventDict) -> str:
        """The line (without its newline) of an event logged with ``method_name`` at ``time_ns``."""
        last = self._renderers.get(fmt)
        if last is None:
            last = self._renderers[fmt] = renderer(fmt)
        event_dict = structlog.processors.add_log_level(None, method_name, event_dict)
        event_dict["timestamp"] = iso_utc(time_ns)
        return str(last(None, method_name, event_dict))


def render(fmt: LogFormat, method_name: str, time_ns: int, event_dict: EventDict) -> str:
    """One event's line (``Renderer.line``) without a kept renderer."""
    return Renderer().line(fmt, method_name, time_ns, event_dict)


def logger(name: str) -> Any:
    return structlog.get_logger(name)


@contextlib.contextmanager
def ship(processor: Processor) -> Iterator[None]:
    """Within the block, every event that passes the level filter goes to ``processor`` alone (which
    hands it on and raises ``structlog.DropEvent``): nothing is rendered or written on this
    interpreter. The configured processors are back after the block."""
    saved = structlog.get_config()["processors"]
    structlog.configure(processors=[processor])
    try:
        yield
    finally:
        structlog.configure(processors=saved)
