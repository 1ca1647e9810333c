"""Structured log lines on stderr: ``level=notice event=started sources=imu,px4 mode=AAINS``.

One line per event, ``key=value`` pairs (values with spaces, quotes or ``=`` are double-quoted), so journald,
grep and log shippers read them alike. Outside systemd each line starts with ``ts=`` (UTC, ms); under systemd
(``$JOURNAL_STREAM`` set) the journal stamps lines itself, and each line starts with the ``<N>`` syslog priority
prefix that journald reads as the entry's priority (``SyslogLevelPrefix=``, on by default).

Levels: ``debug``, ``info``, ``notice`` (a level between info and warning: start, readiness, stop, final
counters; the default), ``warning``, ``error``. Other libraries' records (the bridge, python-can) go through the
same formatter with their message as ``msg=``.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from typing import IO, Any

#: The levels, for callers of :func:`event` (NOTICE is this module's own, between INFO and WARNING).
DEBUG, INFO, NOTICE, WARNING, ERROR = logging.DEBUG, logging.INFO, 25, logging.WARNING, logging.ERROR
logging.addLevelName(NOTICE, "NOTICE")

LEVELS = {"debug": DEBUG, "info": INFO, "notice": NOTICE, "warning": WARNING, "error": ERROR}
_ORDER = ("debug", "info", "notice", "warning", "error")
_SYSLOG_PRIORITY = {logging.DEBUG: 7, logging.INFO: 6, NOTICE: 5, logging.WARNING: 4, logging.ERROR: 3}

log = logging.getLogger("alphanav")


def quote(value: object) -> str:
    """A value as it appears after ``key=``: plain when it can be, else double-quoted with escapes."""
    if isinstance(value, float):
        text = f"{value:.6g}"
    else:
        text = str(value)
    if text and not any(c in text for c in ' "=\\\n\t'):
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


class KeyValueFormatter(logging.Formatter):
    """Formats records as ``key=value`` lines (see the module docstring)."""

    def __init__(self, *, journald: bool) -> None:
        super().__init__()
        self.journald = journald

    def format(self, record: logging.LogRecord) -> str:
        parts: list[str] = []
        if self.journald:
            prefix = f"<{_SYSLOG_PRIORITY.get(record.levelno, 6)}>"
        else:
            prefix = ""
            stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            parts.append(f"ts={stamp}.{int(record.msecs):03d}Z")
        parts.append(f"level={record.levelname.lower()}")
        fields: dict[str, Any] | None = getattr(record, "kv", None)
        if fields is not None:
            parts.append(f"event={quote(record.getMessage())}")
            parts.extend(f"{k}={quote(v)}" for k, v in fields.items())
        else:
            parts.append(f"logger={record.name}")
            parts.append(f"msg={quote(record.getMessage())}")
        if record.exc_info:
            parts.append(f"exc={quote(self.formatException(record.exc_info))}")
        return prefix + " ".join(parts)


def event(level: int, name: str, **fields: object) -> None:
    """Log the event ``name`` with its fields as ``key=value`` pairs."""
    if log.isEnabledFor(level):
        log.log(level, name, extra={"kv": fields})


def level_name(base: str, verbose: int) -> str:
    """``base`` lowered by ``verbose`` steps (``-v``: notice -> info)."""
    return _ORDER[max(0, _ORDER.index(base) - verbose)]


class _StderrHandler(logging.StreamHandler):
    """A StreamHandler on whatever ``sys.stderr`` is when a record is written, not the object it was at setup.

    ``setup`` is called by commands that also run inside other programs (``replay.run`` in the tests, under
    pytest's capture): a handler bound to the ``sys.stderr`` of that moment outlives it on the root logger and
    then writes to a closed stream (``ValueError: I/O operation on closed file``). As :data:`logging.lastResort`.
    """

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property
    def stream(self) -> IO[str]:
        return sys.stderr

    @stream.setter
    def stream(self, value: IO[str]) -> None:  # StreamHandler.__init__ assigns it; the property ignores it
        pass


def setup(level: str, *, stream: IO[str] | None = None) -> logging.Handler:
    """Send every record at ``level`` and above to ``stream`` (default: the current ``sys.stderr``, looked up
    at each record) as key=value lines; returns the handler. Replaces the handler of an earlier call."""
    handler: logging.Handler = logging.StreamHandler(stream) if stream is not None else _StderrHandler()
    handler.setFormatter(KeyValueFormatter(journald=bool(os.environ.get("JOURNAL_STREAM"))))
    root = logging.getLogger()
    for old in list(root.handlers):
        if isinstance(old.formatter, KeyValueFormatter):
            root.removeHandler(old)
    root.addHandler(handler)
    set_level(level)
    return handler


def set_level(level: str) -> None:
    """Change the level (SIGHUP reload)."""
    logging.getLogger().setLevel(LEVELS[level])
