"""A callback that sends this process a real signal at the end of a training step (tests/test_resume.py), given to a
run through the config: `+callbacks.signal._target_=tests.signals.SignalAtStep +callbacks.signal.step=N`."""

from __future__ import annotations

import os
import signal

import lightning as L


class SignalAtStep(L.Callback):
    """os.kill(own pid, `signum`) once the trainer has completed `step` steps, as a scheduler's pre-emption would;
    with `rank`, only in that distributed rank's process."""

    def __init__(self, step: int, signum: int = int(signal.SIGTERM), rank: int | None = None) -> None:
        self.step, self.signum, self.rank = int(step), int(signum), rank

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx: int) -> None:
        if trainer.global_step == self.step and self.rank in (None, trainer.global_rank):
            os.kill(os.getpid(), self.signum)
