"""The mat's time step, owned in one place (:class:`StepControl`).

The step is ``base · 2**level``: level 0 (the automatic step of :mod:`.config`, or ``solver.dt_s``)
while anything in flight is fast, up one level per frame while every bead in flight is slow enough
that it still moves at most the contact bound per step (``solver.dt_growth``), back to 0 at once
when a fibre is placed or a frame is voided. The solver reads the step from a device scalar
(``ChainSolver.dt_dev``), so captured frames do not depend on it.
"""

from __future__ import annotations


class StepControl:
    """The step of the mat's frames.

    Args (SI): ``base`` the level-0 step (s); ``max_level`` log₂ of ``solver.dt_growth`` (within the
    explicit stability bound); ``frame_steps`` steps of a level-0 frame; ``check_every`` base steps a
    frame may span at most (the rest test samples at least as often as at the base step);
    ``velocity`` the deposition speed (m/s: the contact bound is ``velocity · base`` per step);
    ``field_accel`` the field's pull (m/s²).
    """

    def __init__(self, base: float, max_level: int, frame_steps: int, check_every: int, velocity: float,
                 field_accel: float):
        self.base, self.max_level = float(base), int(max_level)
        self.frame_steps, self.check_every = int(frame_steps), int(check_every)
        self.velocity, self.field_accel = float(velocity), float(field_accel)
        self.level = 0

    @property
    def dt(self) -> float:
        """The current step (s)."""
        return self.base * (1 << self.level)

    def frame_len(self, level: int | None = None) -> int:
        """Steps of a frame at ``level`` (default the current one): ``frame_steps``, fewer at the
        longer steps of a level when needed to keep the frame within ``check_every`` base steps."""
        level = self.level if level is None else level
        return max(1, min(self.frame_steps, self.check_every >> level))

    def reset(self):
        """Back to the base step (a fibre arrives at the deposition velocity; a voided frame)."""
        self.level = 0

    def rewind(self, n: int) -> int:
        """After a voided frame of ``n`` steps: the steps of its replacement, half its time at the base
        step (at least one, at most a frame), the level back to 0."""
        n = max(1, min(self.frame_steps, (n << self.level) // 2))
        self.level = 0
        return n

    def choose(self, v: float):
        """The next frame's level from ``v`` (m/s), the fastest bead in flight over this frame: the
        largest step at which a bead at ``v`` plus what the field adds in one frame still moves at most
        the contact bound per step, one level up per frame at most (down at once)."""
        k = min(self.max_level, self.level + 1)
        while k > 0:
            t_frame = self.frame_len(k) * self.base * (1 << k)
            if (v + self.field_accel * t_frame) * (1 << k) <= self.velocity:
                break
            k -= 1
        self.level = k
