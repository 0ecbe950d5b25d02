"""Build datamodule, system, callbacks, loggers and trainer from the composed config; fit; export; evaluate."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import LearningRateMonitor, ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

from ncsdf import run_dir as rd
from ncsdf.callbacks.resume import CheckpointOnSignal, RandomState, TrainingInterrupted
from ncsdf.checkpoints import AUTO, AtomicCheckpointIO, CheckpointError, check_resumable, resolve_ckpt_path
from ncsdf.compute import resolve_config
from ncsdf.data.scene import SceneError
from ncsdf.distributed import process_rank
from ncsdf.extras import missing_extra
from ncsdf.loggers import finish_wandb_runs
from ncsdf.systems.neus import IncompatibleConfigError, NonFiniteLossError
from ncsdf.utils.memory import keep_freed_memory
from ncsdf.utils.numerics import flush_denormals

log = logging.getLogger(__name__)


def resolve_run_dir(cfg: DictConfig) -> Path:
    """Hydra's output directory for this run (or cfg.run_dir outside a Hydra app)."""
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        return Path(HydraConfig.get().runtime.output_dir)
    return Path(cfg.run_dir)


def job_threads(setting: int | str | None) -> int | None:
    """Torch threads for this job: an int as given; `auto` (or null) gives cores / parallel jobs under the
    joblib launcher (`hydra/launcher=parallel`), else None (torch's default: all cores)."""
    if setting not in (None, "auto"):
        return int(setting)
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    launcher = HydraConfig.get().launcher
    if "joblib" not in str(launcher.get("_target_", "")).lower():
        return None
    cores = os.cpu_count() or 1
    n_jobs = int(launcher.get("n_jobs") or 1)
    n_jobs = cores if n_jobs <= 0 else n_jobs
    return max(1, cores // n_jobs)


def apply_machine_settings(machine: DictConfig | None) -> None:
    """The process-wide settings of the `machine` group: subnormal flushing, freed memory kept for reuse, torch
    threads. They change no value (tests/test_numerics.py, tests/test_memory.py), only how fast it comes."""
    machine = machine or {}
    flush_denormals(bool(machine.get("flush_denormals", True)))
    if machine.get("keep_freed_memory", True) and keep_freed_memory():
        log.debug("malloc keeps freed memory for reuse")
    threads = job_threads(machine.get("threads"))
    if threads is not None:
        torch.set_num_threads(threads)
        log.info("torch threads: %d", threads)


def build_loggers(cfg: DictConfig, run_dir: Path) -> list:
    loggers = []
    for name, spec in (cfg.logger or {}).items():
        if spec is None:
            continue
        loggers.append(instantiate(spec, save_dir=str(run_dir)))
    hparams = OmegaConf.to_container(cfg, resolve=True)
    for logger in loggers:
        logger.log_hyperparams(hparams)
    return loggers


def build_callbacks(cfg: DictConfig, run_dir: Path) -> list[L.Callback]:
    """The config's callbacks (MeshExport holds the run's evaluation), then checkpointing: periodic, on a signal,
    and the random generators' states in each checkpoint (ncsdf/callbacks/resume.py)."""
    callbacks = [instantiate(spec) for spec in (cfg.callbacks or {}).values() if spec is not None]
    callbacks += [RandomState(), CheckpointOnSignal(run_dir)]
    callbacks.append(
        ModelCheckpoint(dirpath=str(run_dir / rd.CHECKPOINTS), save_last=True, enable_version_counter=False,
                        every_n_train_steps=cfg.schedule.checkpoint_every, save_top_k=0)  # a resumed run writes on
    )
    callbacks.append(LearningRateMonitor(logging_interval="step"))
    return callbacks


def trainer_arguments(trainer_cfg: DictConfig) -> dict:
    """The `trainer` group as Trainer keyword arguments; a `strategy` with a `_target_` is instantiated."""
    kwargs = OmegaConf.to_container(trainer_cfg, resolve=True)
    if isinstance(kwargs.get("strategy"), dict) and "_target_" in kwargs["strategy"]:
        kwargs["strategy"] = instantiate(trainer_cfg.strategy)
    return kwargs


def build(cfg: DictConfig, run_dir: Path) -> tuple[L.Trainer, L.LightningModule, L.LightningDataModule]:
    """Everything a fit needs, from config alone."""
    datamodule = instantiate(cfg.dataset)
    system = instantiate(cfg.system)
    trainer = L.Trainer(
        default_root_dir=str(run_dir),
        max_steps=cfg.schedule.max_steps,
        val_check_interval=min(cfg.schedule.val_every, cfg.schedule.max_steps),
        check_val_every_n_epoch=None,
        num_sanity_val_steps=0,
        logger=build_loggers(cfg, run_dir) or False,
        callbacks=build_callbacks(cfg, run_dir),
        plugins=[AtomicCheckpointIO()],
        **trainer_arguments(cfg.trainer),
    )
    return trainer, system, datamodule


def run(cfg: DictConfig) -> float | None:
    """Train one config; returns the F-score when the evaluator wrote one (for sweepers)."""
    run_dir = resolve_run_dir(cfg)
    rank_zero = process_rank() == 0  # DDP ranks > 0 (trainer=ddp) share rank 0's run directory and write nothing
    try:
        resolve_config(cfg)
        apply_machine_settings(cfg.get("machine"))  # before the run directory: a bad setting leaves no half-made run behind
        if cfg.ckpt_path == AUTO and (run_dir / rd.MESH).is_file() and rd.fscore(run_dir) is not None:
            log.info("%s: the run has finished already; nothing to resume", run_dir)  # a requeued finished job
            return rd.fscore(run_dir)
        ckpt_path = resolve_ckpt_path(cfg.ckpt_path, run_dir)
        if rank_zero:
            rd.refuse_to_overwrite(run_dir, resuming=ckpt_path is not None)
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / rd.CONFIG).write_text(OmegaConf.to_yaml(cfg, resolve=True))
            (run_dir / rd.INTERRUPTED).unlink(missing_ok=True)
        L.seed_everything(cfg.seed, workers=True)
        finish_wandb_runs()  # never log into a run left open by an earlier job of this process
        trainer, system, datamodule = build(cfg, run_dir)
        if ckpt_path is not None:
            check_resumable(ckpt_path, system)
            log.info("resuming from %s", ckpt_path)
        log.info("compute: %s", system.compute.describe())
        trainer.fit(system, datamodule=datamodule, ckpt_path=ckpt_path)
    except TrainingInterrupted as stop:
        message = (f"training stopped by {stop.signal_name} after step {stop.step}; checkpoint {stop.checkpoint}. "
                   f"Resume with the same overrides plus ckpt_path=auto hydra.run.dir={run_dir}")
        log.warning("%s", message)
        print(message, file=sys.stderr)
        raise SystemExit(stop.exit_code) from None
    except (SceneError, NonFiniteLossError, IncompatibleConfigError, CheckpointError) as exc:
        log.error("%s", exc)
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    except Exception as exc:  # a selected feature's optional extra is missing (wrapped by Hydra's instantiate)
        missing = missing_extra(exc)
        if missing is None:
            raise
        log.error("%s", missing)
        print(f"error: {missing}", file=sys.stderr)
        raise SystemExit(1) from None
    finally:
        finish_wandb_runs()
    return rd.fscore(run_dir) if rank_zero else None  # ranks > 0 end before rank zero has evaluated
