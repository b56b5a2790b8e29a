"""Progress reporting on stderr: tqdm when installed, a plain line printer otherwise."""

from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress(total, "fibres", enabled) as p: p.update(1)``; ``total`` None where the end is not
    known in advance (a solve that stops at convergence)."""

    def __init__(self, total: int | None, unit: str, enabled: bool = True, desc: str = "", initial: int = 0):
        self.total, self.unit, self.enabled, self.desc = total, unit, enabled, desc
        self._bar = None
        self._n = initial
        self._last = 0.0
        if enabled:
            try:
                from tqdm import tqdm

                self._bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, dynamic_ncols=True,
                                 initial=initial)
            except ImportError:
                pass

    def update(self, n: int = 1, **postfix):
        self._n += n
        if not self.enabled:
            return
        if self._bar is not None:
            if postfix:
                self._bar.set_postfix(postfix, refresh=False)
            self._bar.update(n)
        elif time.monotonic() - self._last > 2.0 or (self.total is not None and self._n >= self.total):
            self._last = time.monotonic()
            tail = "".join(f" {k}={v}" for k, v in postfix.items())
            print(f"{self.desc} {self._n}/{self.total if self.total is not None else '?'} {self.unit}{tail}",
                  file=sys.stderr, flush=True)

    def close(self):
        if self._bar is not None:
            self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
