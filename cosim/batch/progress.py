"""The progress a batch shows: runs done out of total, failures so far, the ETA, and the running
runs' own progress.

On a terminal a tqdm bar; otherwise (a log file, a pipe) one line each time the number of finished
runs changes, so that a log holds one line per finished run and nothing else.
"""
from __future__ import annotations

import time


class Progress:
    """Counts finished runs (``done``, ``failed``) and the running runs' fractions; shows them."""

    def __init__(self, total: int, stream, enabled: bool):
        self.total, self.stream, self.enabled = total, stream, enabled and total > 0
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.running: dict[str, float] = {}
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._shown = 0       # runs finished as last shown
        self._last = 0.0      # when the bar's postfix was last refreshed
        self._tqdm = None
        if self.enabled and self.tty:
            from tqdm import tqdm
            self._tqdm = tqdm(total=total, file=stream, unit="run", dynamic_ncols=True, smoothing=0.1,
                              bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} runs [{elapsed}<{remaining}]{postfix}")
            self._tqdm.set_postfix_str("failed 0", refresh=False)

    # ---- what happened ----------------------------------------------------------------
    def started(self, run_id: str) -> None:
        self.running[run_id] = 0.0

    def advanced(self, run_id: str, fraction: float) -> None:
        """A running run's own progress (0..1); shown on a terminal only."""
        if run_id in self.running:
            self.running[run_id] = fraction
            self.update()

    def finished(self, run_id: str, ok: bool) -> None:
        if ok:
            self.done += 1
        else:
            self.failed += 1
        self.running.pop(run_id, None)
        self.update(force=True)

    # ---- showing it -------------------------------------------------------------------
    def _postfix(self) -> str:
        run = " ".join(f"{r[:6]} {100 * f:.0f}%" for r, f in sorted(self.running.items())[:3])
        return f"failed {self.failed}" + (f"; running {run}" if run else "")

    def update(self, force: bool = False) -> None:
        if not self.enabled:
            return
        n = self.done + self.failed
        now = time.perf_counter()
        if self._tqdm is not None:
            if n > self._shown:
                self._tqdm.update(n - self._shown)
                self._shown = n
            if force or now - self._last >= 0.5:
                self._last = now
                self._tqdm.set_postfix_str(self._postfix())
            return
        if n == self._shown:  # a log gets a line per change of the finished count, not per message
            return
        self._shown = n
        el = now - self.t0
        eta = el / n * (self.total - n) if n else float("nan")
        self.stream.write(f"runs: {n}/{self.total} done ({100 * n / self.total:.0f}%), {self.failed} failed, "
                          f"elapsed {el:.0f} s, ETA {eta:.0f} s\n")
        self.stream.flush()

    def close(self) -> None:
        if self._tqdm is not None:
            self.update(force=True)
            self._tqdm.close()
            self._tqdm = None
