"""Logger factories for the `logger` config group; wandb never blocks start-up without a network, and
TensorBoard (an optional extra) fails with one clear error when it is not installed."""

from __future__ import annotations

import logging
import netrc
import os
from collections.abc import Sequence
from pathlib import Path

from ncsdf.extras import require_extra

log = logging.getLogger(__name__)


def wandb_is_logged_in() -> bool:
    """True when an API key is available (env var or ~/.netrc), i.e. online logging can work."""
    if os.environ.get("WANDB_API_KEY"):
        return True
    try:
        auth = netrc.netrc(os.environ.get("NETRC", str(Path.home() / ".netrc"))).authenticators("api.wandb.ai")
    except (FileNotFoundError, netrc.NetrcParseError, OSError):
        return False
    return bool(auth and auth[2])


def resolve_wandb_mode(mode: str) -> str:
    """'auto' -> 'online' when logged in, else 'offline'; WANDB_MODE in the environment wins."""
    env = os.environ.get("WANDB_MODE")
    if env:
        return env
    if mode == "auto":
        return "online" if wandb_is_logged_in() else "offline"
    return mode


def hydra_run_identity() -> tuple[str | None, str | None]:
    """(group, name) of the current Hydra job: in a multirun the sweep directory groups its jobs and each
    job is named by its ablation row and seed (e.g. `hybrid-ips-s1`); (None, None) outside a multirun."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized() or HydraConfig.get().mode != RunMode.MULTIRUN:
        return None, None
    hc = HydraConfig.get()
    overrides = {o.lstrip("+").split("=", 1)[0]: o.split("=", 1)[1] for o in hc.overrides.task if "=" in o}
    parts = [overrides.get("row", f"job{hc.job.num}").replace("_", "-")]
    if "seed" in overrides:
        parts.append(f"s{overrides['seed']}")
    return Path(hc.sweep.dir).as_posix(), "-".join(parts)


def wandb_logger(
    save_dir: str,
    project: str = "ncsdf",
    name: str | None = None,
    group: str | None = None,
    tags: list[str] | None = None,
    mode: str = "auto",
    config: dict | None = None,
):
    """A Lightning WandbLogger in offline mode unless the user is logged in (sync later with
    `wandb sync <run dir>/wandb/offline-run-*`). In a multirun, `group` and `name` default to the
    sweep and the job's row and seed (`hydra_run_identity`)."""
    import wandb
    from lightning.pytorch.loggers import WandbLogger

    auto_group, auto_name = hydra_run_identity()
    group, name = group or auto_group, name or auto_name
    resolved = resolve_wandb_mode(mode)
    if resolved == "offline":
        log.info("wandb: offline mode (not logged in); sync later with `wandb sync %s/wandb/offline-run-*`", save_dir)
    return WandbLogger(
        save_dir=save_dir,
        project=project,
        name=name,
        group=group,
        tags=list(tags) if tags else None,
        mode=resolved,
        config=config,
        settings=wandb.Settings(init_timeout=60, silent=True),
    )


def tensorboard_logger(save_dir: str, name: str = "tensorboard", **kwargs):
    """A Lightning TensorBoardLogger; TensorBoard is the `tensorboard` extra (pip install 'ncsdf[tensorboard]'),
    so without it `logger=tensorboard` stops with a MissingExtraError saying so, before any training."""
    require_extra("tensorboard", ("tensorboard", "tensorboardX"), "logger=tensorboard")
    from lightning.pytorch.loggers import TensorBoardLogger

    return TensorBoardLogger(save_dir=save_dir, name=name, **kwargs)


def finish_wandb_runs() -> None:
    """Close the process's active wandb run, if any: a Hydra multirun runs its jobs in one process,
    and a WandbLogger would otherwise silently log the next job into the previous job's run."""
    import sys

    wandb = sys.modules.get("wandb")
    if wandb is not None and getattr(wandb, "run", None) is not None:
        wandb.finish()


def log_eval_metrics(loggers, payload: dict, step: int, keys: Sequence[str]) -> None:
    """The evaluation metrics `keys` of `payload` (the caller's metric columns) as `eval/*` scalars on every
    logger; on wandb also in the run summary and as a one-row table."""
    from lightning.pytorch.loggers import WandbLogger

    keys = list(keys)
    scalars = {f"eval/{k}": float(payload[k]) for k in keys}
    for logger in loggers:
        logger.log_metrics(scalars, step=step)
        if isinstance(logger, WandbLogger):
            import wandb

            logger.experiment.summary.update({**scalars, "eval/protocol": payload["protocol"],
                                              "eval/threshold": payload["threshold"]})
            columns = ["run", "scene", "protocol", "threshold"] + keys
            row = [payload.get("run"), payload.get("scene"), payload["protocol"], payload["threshold"]]
            logger.experiment.log({"eval/table": wandb.Table(columns=columns, data=[row + [payload[k] for k in keys]])})


def log_sweep_table(project: str, group: str, header: list[str], rows: list[list], mode: str = "auto") -> None:
    """The sweep's method table as a wandb Table in a `summary` run of the sweep's group."""
    import wandb

    run = wandb.init(project=project, group=group, name="summary", job_type="summary", mode=resolve_wandb_mode(mode),
                     reinit=True, settings=wandb.Settings(init_timeout=60, silent=True))
    run.log({"sweep/summary": wandb.Table(columns=header, data=rows)})
    run.finish()
