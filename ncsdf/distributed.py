"""Multi-process training (`trainer=ddp`): the DDP strategy it selects, and which process this is.

Lightning's `ddp` strategy starts rank 0 as the `python launch.py` process itself and re-runs the same
command for ranks 1..N-1 with `hydra.run.dir=<rank 0's run directory>` (its Hydra support), so every
rank composes the same config and works in the same run directory; rank zero alone writes into it.
"""

from __future__ import annotations

import torch
from lightning.pytorch.strategies import DDPStrategy as LightningDDPStrategy
from lightning.pytorch.utilities.rank_zero import rank_zero_only
from torch.nn import Module

from ncsdf.data.samplers import rank_seed
from ncsdf.systems.neus import IncompatibleConfigError


def process_rank() -> int:
    """This process's global rank as Lightning reads it from the environment before the trainer starts
    (RANK, LOCAL_RANK, SLURM_PROCID, ...): 0 in a single-process run and in DDP's rank 0."""
    return int(getattr(rank_zero_only, "rank", 0) or 0)


class DDPStrategy(LightningDDPStrategy):
    """Lightning's DDP that also averages the gradients of parameters frozen when the model is wrapped,
    and gives each rank > 0 its own stream of torch's global RNG once the model is wrapped.

    DistributedDataParallel all-reduces only the parameters that require grad at wrap time. NCSDFSystem
    freezes f_n in stage 1 and unfreezes it at `stage2_start`: under plain DDP its gradients would never
    be averaged and each rank would train its own f_n. Here every parameter is registered (its freeze
    state restored right after), and `find_unused_parameters` (default true) lets a frozen or idle f_n
    sit out a step (stage 1; a rank whose batch has no textured ray).
    """

    def __init__(self, *args, find_unused_parameters: bool = True, **kwargs) -> None:
        super().__init__(*args, find_unused_parameters=find_unused_parameters, **kwargs)

    def _configure_launcher(self) -> None:
        super()._configure_launcher()
        relaunching = self._start_method == "popen" and not self.cluster_environment.creates_processes_externally
        if relaunching and self.num_processes > 1 and _hydra_multirun():
            # Lightning would re-run `launch.py -m ...` for ranks > 0: a whole second sweep, not this job.
            raise IncompatibleConfigError(
                "trainer=ddp with trainer.devices > 1 runs single jobs (python launch.py without -m); for a sweep "
                "run each job on its own, or let the cluster start one process per device (SLURM ntasks_per_node)")

    def configure_ddp(self) -> None:
        super().configure_ddp()
        if self.global_rank > 0:
            # The model is built and broadcast: from here on ranks > 0 draw their own sample jitter and
            # importance samples (torch's global RNG), as they draw their own pixels; rank 0 keeps its stream.
            torch.manual_seed(rank_seed(torch.initial_seed(), self.global_rank))

    def _setup_model(self, model: Module):
        frozen = [p for p in model.parameters() if not p.requires_grad]
        for p in frozen:
            p.requires_grad_(True)
        try:
            return super()._setup_model(model)
        finally:
            for p in frozen:
                p.requires_grad_(False)


def _hydra_multirun() -> bool:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN
