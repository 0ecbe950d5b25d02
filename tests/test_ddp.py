"""Multi-process training (`trainer=ddp`): per-rank ray streams, gradients of a late-unfrozen f_n averaged
over ranks, and a 2-process CPU (gloo) run through launch.py that writes one run directory, once."""

from __future__ import annotations

import datetime
import faulthandler
import json
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from hydra.utils import instantiate
from torch import nn

from ncsdf.data.samplers import RandomPixelSampler, rank_seed
from tests.conftest import compose_config

ROOT = Path(__file__).resolve().parents[1]


# ---- per-rank ray streams ---------------------------------------------------------------------------
def _draws(sampler, n: int = 64, steps: int = 3) -> list[torch.Tensor]:
    return [sampler.sample(n, step, 10) for step in range(steps)]


def test_rank_zero_keeps_the_seed_stream_and_other_ranks_get_their_own():
    scene = SimpleNamespace(num_images=4, height=6, width=8, masks=None)
    expected = torch.Generator().manual_seed(7)  # the stream of seed 7 before ranks existed
    assert all(torch.equal(d, torch.randint(0, 4 * 6 * 8, (64,), generator=expected))
               for d in _draws(RandomPixelSampler(scene, seed=7).set_rank(0)))
    rank1 = _draws(RandomPixelSampler(scene, seed=7).set_rank(1))
    assert not any(torch.equal(a, b) for a, b in zip(rank1, _draws(RandomPixelSampler(scene, seed=7))))
    assert all(torch.equal(a, b) for a, b in zip(rank1, _draws(RandomPixelSampler(scene, seed=rank_seed(7, 1)))))
    seeds = {rank_seed(s, r) for s in range(8) for r in range(8)}
    assert len(seeds) == 64 and all(0 <= s < 2**32 for s in seeds)  # no (seed, rank) shares a stream


@pytest.mark.parametrize("sampler", ["random", "ips"])
def test_datamodule_draws_each_trainer_rank_its_own_rays(sampler, tmp_path):
    """`on_after_batch_transfer` (the training path) uses `trainer.global_rank`; rank 0 equals the
    single-process path `training_batch`."""
    cache = [f"sampler.cache_dir={tmp_path}"] if sampler == "ips" else []
    cfg = compose_config(["dataset=analytic/tiny", f"sampler={sampler}", "schedule=smoke", "seed=3", *cache])

    def rays(rank: int | None) -> list[torch.Tensor]:
        dm = instantiate(cfg.dataset)
        dm.setup("fit")
        if rank is None:
            return [dm.training_batch(step, 100)["rays_d"] for step in range(3)]
        dm.trainer = SimpleNamespace(training=True, global_step=0, max_steps=100, global_rank=rank)
        out = []
        for step in range(3):
            dm.trainer.global_step = step
            out.append(dm.on_after_batch_transfer(torch.tensor(step), 0)["rays_d"])
        return out

    single, rank0, rank1 = rays(None), rays(0), rays(1)
    assert all(torch.equal(a, b) for a, b in zip(single, rank0))
    assert not any(torch.equal(a, b) for a, b in zip(rank0, rank1))


# ---- gradients of parameters frozen at wrap time ----------------------------------------------------
class _Toy(nn.Module):
    """`b` plays f_n: frozen and unused in stage 1, trained from stage 2."""

    def __init__(self) -> None:
        super().__init__()
        self.a, self.b = nn.Linear(3, 3), nn.Linear(3, 1)

    def forward(self, x: torch.Tensor, stage2: bool) -> torch.Tensor:
        h = self.a(x)
        return self.b(h).sum() if stage2 else h.sum()


def _three_steps_under(cls, rank: int) -> dict:
    """Two stage-1 steps and one stage-2 step of _Toy wrapped by strategy class `cls`; whether each weight's
    gradient came out equal on both ranks. The DDP wrapper is freed when this returns: freeing it after
    the process group is destroyed can hang the worker."""
    torch.manual_seed(0)
    model = _Toy()
    model.b.requires_grad_(False)
    ddp = cls(parallel_devices=[torch.device("cpu")] * 2, find_unused_parameters=True)._setup_model(model)
    frozen_after_wrap = not model.b.weight.requires_grad
    torch.manual_seed(100 + rank)  # each rank its own data
    for stage2 in (False, False, True):
        model.b.requires_grad_(stage2)
        model.zero_grad(set_to_none=True)
        ddp(torch.randn(8, 3), stage2).backward()
    grads = torch.cat([model.a.weight.grad.reshape(-1), model.b.weight.grad.reshape(-1)])
    gathered = [torch.zeros_like(grads) for _ in range(2)]
    dist.all_gather(gathered, grads)
    return {"frozen_after_wrap": frozen_after_wrap,
            "a_equal": torch.equal(gathered[0][:9], gathered[1][:9]),
            "b_equal": torch.equal(gathered[0][9:], gathered[1][9:])}


def _grad_sync_worker(rank: int, store: str, out: str) -> None:
    from lightning.pytorch.strategies import DDPStrategy as LightningDDPStrategy

    from ncsdf.distributed import DDPStrategy

    faulthandler.dump_traceback_later(240, exit=True)  # a hung worker prints where it hangs, then exits
    # a bounded wait: a rank that never arrives fails the test instead of hanging it
    dist.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=2,
                            timeout=datetime.timedelta(seconds=120))
    try:
        result = {name: _three_steps_under(cls, rank)
                  for name, cls in (("ncsdf", DDPStrategy), ("lightning", LightningDDPStrategy))}
        if rank == 0:
            torch.save(result, out)
    finally:
        dist.destroy_process_group()


def test_a_parameter_unfrozen_after_wrapping_is_averaged_over_ranks(tmp_path):
    """NCSDFSystem unfreezes f_n at stage2_start; plain DDP (wrapped while f_n was frozen) would leave its
    gradients per rank and each rank would train its own f_n."""
    out = tmp_path / "result.pt"
    context = mp.start_processes(_grad_sync_worker, args=(str(tmp_path / "store"), str(out)), nprocs=2,
                                 join=False, start_method="spawn")
    deadline = time.monotonic() + 300
    while not context.join(timeout=5):
        if time.monotonic() > deadline:
            for process in context.processes:
                process.kill()
            pytest.fail("the two gloo worker processes did not finish within 300 s")
    result = torch.load(out)
    assert result["ncsdf"] == {"frozen_after_wrap": True, "a_equal": True, "b_equal": True}
    assert result["lightning"]["a_equal"] and not result["lightning"]["b_equal"]


# ---- config and launch.py ----------------------------------------------------------------------------
def test_trainer_group_default_is_one_process_and_ddp_builds_its_strategy():
    from ncsdf.train import trainer_arguments

    cfg = compose_config(["trainer=ddp", "trainer.devices=2", "trainer.accelerator=cpu"])
    assert cfg.trainer.strategy._target_ == "ncsdf.distributed.DDPStrategy"
    assert cfg.trainer.use_distributed_sampler is False and cfg.trainer.precision == "32-true"
    assert compose_config([]).trainer.get("strategy") is None and compose_config([]).trainer.devices == 1
    kwargs = trainer_arguments(cfg.trainer)
    assert type(kwargs["strategy"]).__name__ == "DDPStrategy"


def test_ddp_refuses_a_local_multirun(tmp_path):
    """Lightning would re-run `launch.py -m ...` for rank 1: a second sweep instead of this job."""
    cmd = [sys.executable, "launch.py", "-m", "dataset=analytic/tiny", "schedule=smoke", "trainer=ddp",
           "trainer.devices=2", "trainer.accelerator=cpu", "seed=0", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "runs single jobs" in proc.stderr, proc.stderr[-2000:]


# The tiny analytic room, a small grid, 300 steps: F@0.2 m 0.64-0.70 over seeds 0-2 in one process and
# in two, same-seed difference at most 0.02 (measured, 256 rays/step); F@5 cm is still ~0.03 after this
# short a run, so the test scores at 0.2 m where F is mid-range and moves with the reconstruction.
E2E = ["dataset=analytic/tiny", "sampler=random", "nc=off", "schedule=smoke", "geometry=grid", "geometry.num_levels=6",
       "geometry.max_resolution=64", "geometry.log2_hashmap_size=15", "schedule.max_steps=300", "schedule.val_every=300",
       "eval.settings.threshold=0.2", "eval.settings.num_surface_points=5000", "eval.write_pictures=false",
       "trainer.enable_progress_bar=false", "seed=0"]
RAYS = 256                # rays per optimisation step in total: 1 x RAYS, or 2 ranks x RAYS / 2
F_TOLERANCE = 0.1         # |F(2 processes) - F(1 process)|: 1.5x the whole spread measured over seeds and modes
F_FLOOR = 0.5             # both runs must have learnt the room


def _launch(args: list[str], tmp_path: Path, name: str) -> tuple[Path, str]:
    out = tmp_path / name
    cmd = [sys.executable, "launch.py", *E2E, *args, f"output_root={out}"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = [p.parent for p in out.rglob("config_resolved.yaml")]
    assert len(runs) == 1, runs  # the default run dir `${output_root}/<date>/<time>`, one for all ranks
    return runs[0], proc.stdout + proc.stderr


def test_two_cpu_processes_write_one_run_and_match_one_process(tmp_path):
    run, output = _launch([f"schedule.rays_per_batch={RAYS // 2}", "trainer=ddp", "trainer.devices=2",
                           "trainer.accelerator=cpu"], tmp_path, "ddp")
    assert "Starting with 2 processes" in output and "distributed_backend=gloo" in output
    out = tmp_path / "ddp"
    assert [p.relative_to(out) for p in out.rglob("*.ply")] == [run.relative_to(out) / "mesh.ply"]
    assert [p.relative_to(out) for p in out.rglob("metrics.json")] == [run.relative_to(out) / "metrics.json"]
    assert (run / "checkpoints" / "last.ckpt").is_file() and len(list(out.rglob("*.ckpt"))) == 1
    assert sorted(p.name for p in (run / "val").iterdir()) == sorted(
        f"step000300_view{v:02d}_{k}.png" for v in (0, 1) for k in ("depth", "normal_sdf", "rgb"))
    assert (run / "train_ddp_process_1.log").is_file()  # rank 1 ran in rank 0's run directory (Hydra's job log)
    f_ddp = json.loads((run / "metrics.json").read_text())["fscore"]

    single, _ = _launch([f"schedule.rays_per_batch={RAYS}", "machine.threads=1"], tmp_path, "single")
    f_single = json.loads((single / "metrics.json").read_text())["fscore"]
    assert min(f_ddp, f_single) > F_FLOOR, (f_ddp, f_single)
    assert abs(f_ddp - f_single) <= F_TOLERANCE, (f_ddp, f_single)
