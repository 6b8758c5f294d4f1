"""Progress of a study run on the console: tqdm bars with an ETA on a terminal, clean log lines elsewhere.

One object serves every study (the CLI passes it as ``progress``), with a meaningful unit per study:

* ``progress(name, k, n, t, t_final)`` — simulated runs: a bar per run in simulated seconds, with the run's
  full name and its place ``[k+1/n]``; a run that stops early closes its bar (the summary is never glued
  onto it) and a run's last line is printed once;
* ``progress.samples(done, total, failed, rate)`` — sampled studies (Monte Carlo): samples;
* ``progress.points(label, done, total, rate)`` — independent points (the margins study): points;
* ``progress.items(label, done, total)`` — the proof audit's items;
* ``progress.note(text)`` — a one-off line above any open bar.

On a terminal the bars are tqdm's (rate, elapsed time and ETA; tqdm is well kept and handles terminals
and notebooks). When stderr is not a terminal (CI logs, a file, a pipe) there are no carriage returns: a
line per run and per decile of progress, so a log reads top to bottom.
"""

from __future__ import annotations

import sys
from typing import Any, TextIO

__all__ = ["ConsoleProgress"]


class ConsoleProgress:
    """Progress on ``stream`` (default: the stderr of the call): tqdm on a terminal, decile lines otherwise.

    Parameters
    ----------
    stream : file-like, optional
        Where to write (default ``sys.stderr``).
    tty : bool, optional
        Force the terminal (True) or log (False) form; default: ``stream.isatty()``.
    """

    def __init__(self, stream: TextIO | None = None, tty: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr  # the stderr of the call, not of the import
        self.tty = bool(self.stream.isatty()) if tty is None else tty
        self._bars: dict[str, Any] = {}
        self._last: dict[Any, int] = {}
        self._run: tuple[int, int] | None = None  # (k, n) of the run whose bar is open
        self._finished: set[tuple[int, int, str]] = set()  # runs whose bar was closed at their end

    # ------------------------------------------------------------------ helpers
    def _bar(self, key: str, **kwargs: Any):
        from tqdm import tqdm

        bar = self._bars.get(key)
        if bar is None:
            bar = tqdm(file=self.stream, dynamic_ncols=True, leave=True, **kwargs)
            self._bars[key] = bar
        return bar

    def _close(self, key: str) -> None:
        bar = self._bars.pop(key, None)
        if bar is not None:
            bar.close()

    def _decile(self, key: Any, frac: float, line: str) -> None:
        decile = int(10 * min(max(frac, 0.0), 1.0))
        if self._last.get(key, -1) < decile:
            self._last[key] = decile
            self.stream.write(line + "\n")
            self.stream.flush()

    # ------------------------------------------------------------------ runs
    def __call__(self, name: str, k: int, n: int, t: float, t_final: float) -> None:
        frac = t / t_final if t_final else 1.0
        if (k, n, name) in self._finished:
            return  # a run's last report may come twice (the last step, then the end of the run): print it once
        if self._run is not None and self._run != (k, n):
            self._close("run")  # the previous run ended (perhaps early): its bar is closed before the next
        self._run = (k, n)
        if not self.tty:
            self._decile(("run", k, n), frac, f"[{k + 1}/{n}] {name}: t = {t:.2f} / {t_final:g} s")
            return
        bar = self._bar("run", total=float(t_final), desc=f"[{k + 1}/{n}] {name}", unit="s sim",
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:g} s "
                                   "[{elapsed}<{remaining}]")
        bar.n = min(float(t), float(t_final))
        bar.refresh()
        if frac >= 1.0:
            self._close("run")
            self._run = None
            self._finished.add((k, n, name))

    # ------------------------------------------------------------------ counts
    def _count(self, key: str, done: int, total: int, unit: str, postfix: str, line: str) -> None:
        frac = done / total if total else 1.0
        if not self.tty:
            self._decile(key, frac, f"[{100 * frac:3.0f} %] {line}")
            return
        bar = self._bar(key, total=total, unit=f" {unit}", desc=unit + "s")
        bar.n = done
        bar.set_postfix_str(postfix, refresh=False)
        bar.refresh()
        if done >= total:
            self._close(key)

    def samples(self, done: int, total: int, failed: int, rate: float) -> None:
        """Samples done of total, the rate (samples/s) and how many did not complete."""
        self._count("samples", done, total, "sample", f"{failed} not completed",
                    f"samples {done}/{total}, {rate:.2f}/s, {failed} not completed")

    def points(self, label: str, done: int, total: int, rate: float) -> None:
        """Points done of total, the rate (points/s) and the last one."""
        self._count("points", done, total, "point", f"last: {label}",
                    f"points {done}/{total}, {rate:.2f}/s, last: {label}")

    def items(self, label: str, done: int, total: int) -> None:
        """Audit items done of total, and the last one."""
        self._count("items", done, total, "item", f"last: {label}", f"items {done}/{total}, last: {label}")

    def note(self, text: str) -> None:
        """A one-off line, written above any open bar."""
        if self.tty and self._bars:
            from tqdm import tqdm

            tqdm.write(text, file=self.stream)
        else:
            self.stream.write(text + "\n")
            self.stream.flush()

    def close(self) -> None:
        """Close every open bar (before the study's summary lines)."""
        for key in list(self._bars):
            self._close(key)
        self._run = None
