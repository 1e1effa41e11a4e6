"""The launcher's live status line: one line on a terminal, rewritten in place about once a second."""

from __future__ import annotations

import math
from typing import TextIO

STATUS_PERIOD_S = 1.0


def status_text(*, t: float, rate_hz: float | None, error_norm: float, enabled: bool, late: int | None) -> str:
    """``t 12.345 s | 1000 steps/s | |e| 3.2e-01 | enabled | late 0``."""
    rate = "-" if rate_hz is None else f"{rate_hz:.0f}"
    error = "-" if math.isnan(error_norm) else f"{error_norm:.2e}"
    late_text = "-" if late is None else str(late)
    state = "enabled" if enabled else "disabled"
    return f"t {t:9.3f} s | {rate:>5} steps/s | |e| {error} | {state} | late {late_text}"


class StatusLine:
    """Writes status texts to ``stream`` over each other (carriage return, erase line) if ``active``."""

    def __init__(self, stream: TextIO, *, active: bool) -> None:
        self._stream, self.active = stream, active
        self._shown = False

    def show(self, text: str) -> None:
        if self.active:
            self._stream.write(f"\r\x1b[K{text}")
            self._stream.flush()
            self._shown = True

    def clear(self) -> None:
        """Erase the line (before the summary or an error is printed)."""
        if self._shown:
            self._stream.write("\r\x1b[K")
            self._stream.flush()
            self._shown = False
