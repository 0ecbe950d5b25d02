"""Interrupt-safe training: a resumed run draws what the interrupted one would have drawn, and a signal ends a run
with a checkpoint of the step it reached.

- `RandomState` keeps the global random generators (torch's CPU and CUDA ones, numpy's, Python's) in every
  checkpoint: the stratified samples' jitter and the up-sampling's draws come from them. A resumed run takes them
  back just before its first step, after the data loader has made its iterator (which draws from torch's
  generator too, once, where the uninterrupted run did so at step 0).
- `CheckpointOnSignal` turns SIGTERM and SIGINT (a scheduler's pre-emption or time limit, Ctrl+C) into a checkpoint
  at the end of the current step, `checkpoints/last.ckpt`, and a `TrainingInterrupted` that the launcher reports
  with the command that resumes. On SIGUSR1 / SIGUSR2 it checkpoints first and then calls the handler that was
  there before (Lightning's SLURM requeue, submitit's), so a requeued job resumes with `ckpt_path=auto`.

The rest of the state is saved by its owner: the pixel sampler's stream by the DataModule, the up-sampling grid as
the cache module's extra state, the stage as the system's buffer, optimiser and schedule by Lightning.
"""

from __future__ import annotations

import logging
import random
import signal
from pathlib import Path

import lightning as L
import numpy as np
import torch

from ncsdf import run_dir as rd
from ncsdf.utils.per_rank import gather_per_rank, own_state

log = logging.getLogger(__name__)

# SIGTERM: a scheduler's pre-emption or time limit; SIGINT: Ctrl+C; SIGUSR1 / SIGUSR2: the warnings that Lightning's
# SLURM environment and submitit (hydra/launcher=slurm) requeue a job on, whose own handlers run after the checkpoint
SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGUSR1, signal.SIGUSR2)
REQUEUE_SIGNALS = (signal.SIGUSR1, signal.SIGUSR2)


class TrainingInterrupted(Exception):
    """A signal stopped training after `step`; `checkpoint` holds that step."""

    def __init__(self, step: int, signal_name: str, checkpoint: Path) -> None:
        super().__init__(f"{signal_name} at step {step}; checkpoint {checkpoint}")
        self.step, self.signal_name, self.checkpoint = step, signal_name, checkpoint
        self.exit_code = 128 + int(getattr(signal, signal_name))


class RandomState(L.Callback):
    """The global random generators' states in every checkpoint, given back at the first step of a resumed fit."""

    def __init__(self) -> None:
        self._pending: dict | None = None

    def state_dict(self) -> dict:
        # numpy's key as a tensor: checkpoints load with torch's weights_only, which takes tensors, not arrays
        name, keys, pos, has_gauss, gauss = np.random.get_state()
        state = {"torch": torch.get_rng_state(), "python": random.getstate(),
                 "numpy": (name, torch.from_numpy(keys.astype(np.int64)), pos, has_gauss, gauss)}
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            state["cuda"] = torch.cuda.get_rng_state_all()
        return {"ranks": gather_per_rank(state)}  # each rank draws its own jitter (ncsdf/distributed.py)

    def load_state_dict(self, state_dict: dict) -> None:
        self._pending = own_state(state_dict.get("ranks", []))

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx: int) -> None:
        if self._pending is None:
            return
        state, self._pending = self._pending, None
        torch.set_rng_state(state["torch"])
        name, keys, pos, has_gauss, gauss = state["numpy"]
        np.random.set_state((name, keys.numpy().astype(np.uint32), pos, has_gauss, gauss))
        random.setstate(state["python"])
        if "cuda" in state and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda"])


class CheckpointOnSignal(L.Callback):
    """SIGTERM or SIGINT during training: finish the step, write `last.ckpt` and `interrupted.json`, stop."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = Path(run_dir)
        self._received: str | None = None
        self._frame = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum: int, frame) -> None:
        if self._received is None:
            log.warning("%s received: stopping after this step with a checkpoint", signal.Signals(signum).name)
        self._received = signal.Signals(signum).name
        self._frame = frame

    def on_train_start(self, trainer, pl_module) -> None:
        self._received = None
        for sig in SIGNALS:
            try:
                self._previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread (a launcher's worker): the scheduler's own handling applies
                log.debug("cannot handle %s outside the main thread", sig)

    def _agreed_signal(self, trainer) -> int:
        """The signal this process received (0: none), or under DDP the largest any rank received: a scheduler may
        signal one process only, and every rank must write the checkpoint together."""
        received = int(getattr(signal, self._received)) if self._received else 0
        if trainer.world_size > 1 and torch.distributed.is_available() and torch.distributed.is_initialized():
            flag = torch.tensor([received], device=trainer.strategy.root_device)
            torch.distributed.all_reduce(flag, op=torch.distributed.ReduceOp.MAX)
            received = int(flag.item())
        return received

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx: int) -> None:
        agreed = self._agreed_signal(trainer)
        if not agreed:
            return
        own, name = self._received, signal.Signals(agreed).name
        path = rd.checkpoint_path(self.run_dir)
        trainer.save_checkpoint(path)
        if trainer.is_global_zero:
            rd.write_interrupted(self.run_dir, trainer.global_step, name)
        previous = self._previous.get(getattr(signal, own)) if own else None
        if own and getattr(signal, own) in REQUEUE_SIGNALS and callable(previous):
            previous(int(getattr(signal, own)), self._frame)  # the scheduler's requeue, the checkpoint on disk
        raise TrainingInterrupted(trainer.global_step, name, path)

    def _restore_handlers(self) -> None:
        """The handlers that were there before training, once: as training ends (mesh export and evaluation, and
        Lightning's own teardown of its SIGTERM handler, come after it) or when it fails."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def on_train_end(self, trainer, pl_module) -> None:
        self._restore_handlers()

    def on_exception(self, trainer, pl_module, exception: BaseException) -> None:
        self._restore_handlers()

    def teardown(self, trainer, pl_module, stage: str) -> None:
        self._restore_handlers()
