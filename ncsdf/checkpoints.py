"""Checkpoints a run can trust: written atomically, checked before a resume, found by `ckpt_path=auto`.

A checkpoint is written to a temporary file beside its target and renamed over it (`AtomicCheckpointIO`), so a
run killed while writing leaves the previous `last.ckpt` whole. Before a fit resumes, `check_resumable` reads the
file and compares it with the system just built from the config: an unreadable file or one of another model or
another config ends the run with one line naming the file and the mismatch, not a traceback from deep inside
Lightning.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO
from torch import nn

from ncsdf import run_dir as rd

AUTO = "auto"


class CheckpointError(Exception):
    """A checkpoint that cannot be resumed from; the message names the file and why."""


class AtomicCheckpointIO(TorchCheckpointIO):
    """Lightning's torch checkpoint format, written to `<path>.tmp` and renamed over `path` once complete."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: str | Path, storage_options: Any | None = None) -> None:
        path = Path(path)
        partial = path.with_name(path.name + ".tmp")
        super().save_checkpoint(checkpoint, partial, storage_options)
        os.replace(partial, path)


def resolve_ckpt_path(setting: str | None, run_dir: Path) -> str | None:
    """The checkpoint to resume from: None, the path given, or for `auto` the run directory's `last.ckpt` when
    there is one (else None: a fresh start), so that a requeued job continues by itself."""
    if setting is None:
        return None
    if str(setting) != AUTO:
        if not Path(setting).is_file():
            raise CheckpointError(f"{setting}: no such checkpoint (ckpt_path)")
        return str(setting)
    last = rd.checkpoint_path(run_dir)
    return str(last) if last.is_file() else None


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def check_resumable(path: str | Path, system: nn.Module) -> None:
    """Raise CheckpointError unless `path` is a whole checkpoint of this system: the same parameter names and
    shapes and the same hyperparameters."""
    try:  # memory-mapped: names and shapes are compared without reading the tensors, which Lightning loads next
        checkpoint = torch.load(path, map_location="cpu", weights_only=False, mmap=True)
    except Exception as error:  # torch's messages for a truncated zip are long and say nothing of the cause
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(error).__name__}: {_first_line(error)}); "
                              "it may have been cut off while written: resume from an earlier one") from None
    if not isinstance(checkpoint, dict) or "state_dict" not in checkpoint:
        raise CheckpointError(f"{path}: not a Lightning checkpoint (no state_dict)")
    saved, expected = checkpoint["state_dict"], system.state_dict()
    missing = sorted(set(expected) - set(saved))
    unexpected = sorted(set(saved) - set(expected))
    reshaped = sorted(k for k in set(saved) & set(expected) if isinstance(expected[k], torch.Tensor)
                      and getattr(saved[k], "shape", None) != expected[k].shape)
    if missing or unexpected or reshaped:
        parts = [f"{len(names)} {what} ({', '.join(names[:3])}{', ...' if len(names) > 3 else ''})"
                 for what, names in (("missing", missing), ("unexpected", unexpected), ("of another shape", reshaped))
                 if names]
        raise CheckpointError(f"{path}: a checkpoint of another model (another geometry, size or method?): "
                              f"parameters {'; '.join(parts)}")
    hparams = dict(getattr(system, "hparams", {}))
    saved_hparams = dict(checkpoint.get("hyper_parameters", {}))
    differing = sorted(k for k in set(hparams) | set(saved_hparams) if hparams.get(k) != saved_hparams.get(k))
    if differing:
        shown = ", ".join(f"{k}: {saved_hparams.get(k)!r} there, {hparams.get(k)!r} here" for k in differing[:3])
        raise CheckpointError(f"{path}: a checkpoint of another config ({shown}{', ...' if len(differing) > 3 else ''})"
                              "; resume with the overrides the run was started with")
