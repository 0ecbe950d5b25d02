"""State that differs between distributed ranks (each rank's pixel stream and random generators), saved for all of
them: a checkpoint is written by rank 0 alone, so each rank's part is gathered into it and each rank takes its own
back on resume."""

from __future__ import annotations

from typing import Any

import torch.distributed as dist


def _distributed() -> bool:
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def gather_per_rank(state: Any) -> list[Any]:
    """[rank 0's state, rank 1's, ...] on every rank (a collective: every rank calls it, as every rank builds the
    checkpoint's contents); [state] in a single process."""
    if not _distributed():
        return [state]
    states: list[Any] = [None] * dist.get_world_size()
    dist.all_gather_object(states, state)
    return states


def own_state(states: list[Any]) -> Any | None:
    """This rank's entry of `gather_per_rank`'s list; None for a rank the checkpoint has no entry for (a run resumed
    on more processes than it was saved from keeps that rank's fresh stream)."""
    rank = dist.get_rank() if _distributed() else 0
    return states[rank] if rank < len(states) else None
