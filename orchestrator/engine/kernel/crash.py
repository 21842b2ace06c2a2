"""A trial in the command's own process that an FMU crashes: one line on stderr that says which component
was in which call (``engine.calls``), written by the native extension's signal handler."""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..calls import CALLS, FMI_CALLS, CallRecord, current, note_into
from . import _native

CRASH_MEND = ("that component's code crashed: run it alone, or ask whoever made it; with --isolate the "
              "command outlives the crash and says so")


@contextmanager
def crash_report(prefix: str, folder: Path | None = None) -> Iterator[CallRecord | None]:
    """While in the block: a fatal signal (``calls.FATAL_SIGNALS``) writes ``<prefix> (signal SIGSEGV)
    <where><when>; mend: ...`` to stderr, then the process ends by that signal; ``folder`` (made for the
    trial's results) is removed then if it is still empty. Yields the record the
    kernels note into; None without the native extension (no handler, nothing noted: ``engine.calls``)
    or where a record is kept already (an isolated trial's process: its parent reports)."""
    if _native is None or current() is not None:
        yield current()
        return
    record = CallRecord()
    fmi = tuple(f" ({FMI_CALLS[c]})" if c in FMI_CALLS else "" for c in CALLS)
    _native.crash_watch(record.buffer, CALLS, fmi, prefix, CRASH_MEND, None if folder is None else str(folder))
    record.announce = _native.crash_names
    note_into(record)
    try:
        yield record
    finally:
        note_into(None)
        _native.crash_unwatch()
