"""keep_freed_memory: large freed blocks are reused without page faults, training's values do not change, and
the run applies it as the `machine` group says. Each check that needs glibc's default malloc runs in a fresh
process."""

from __future__ import annotations

import json
import platform
import subprocess
import sys
import textwrap

import pytest

from ncsdf import train
from ncsdf.utils.memory import has_glibc_malloc, keep_freed_memory
from tests.conftest import CONF_DIR

needs_glibc = pytest.mark.skipif(not has_glibc_malloc(), reason="keep_freed_memory acts on glibc's malloc only")


def run_script(source: str, *args: str) -> dict:
    """Run `source` in a fresh Python process (glibc's default malloc settings) and parse its last stdout line."""
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(source), *args], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


PAGE_FAULTS = """
    import json, resource, sys
    import torch
    from ncsdf.utils.memory import keep_freed_memory

    def faults_of_a_new_block(floats: int) -> int:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        block = torch.ones(floats)  # written in full
        del block
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

    big, smaller = 2**25, 2**25 - 2**21  # 128 MiB, 120 MiB
    faults_of_a_new_block(big)
    default = faults_of_a_new_block(smaller)
    applied = keep_freed_memory() if sys.argv[1] == "keep" else None
    faults_of_a_new_block(big)  # the first block after the switch grows the heap
    # A smaller block fits in the freed one wherever it lies in the heap. (The same size may not: torch's 64-byte
    # aligned allocation asks malloc for a little more than the block, which a freed block of that size
    # cannot give when live objects keep it from merging with the heap's free top; training's many sizes
    # and frees coalesce into larger free regions.)
    print(json.dumps({"applied": applied, "default": default, "after": faults_of_a_new_block(smaller)}))
"""


@needs_glibc
def test_a_freed_large_block_is_reused_without_page_faults():
    pages = (2**25 - 2**21) * 4 // 4096  # of the 120 MiB block
    kept = run_script(PAGE_FAULTS, "keep")
    assert kept["applied"] is True
    assert kept["default"] > 0.9 * pages, "glibc's default maps a large block afresh each time"
    assert kept["after"] < 0.02 * pages, kept
    plain = run_script(PAGE_FAULTS, "plain")
    assert plain["after"] > 0.9 * pages, "without the switch every new block faults its pages in again"


TRAIN_STEPS = """
    import hashlib, json, sys
    import torch
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate
    from ncsdf.utils.memory import keep_freed_memory

    if sys.argv[2] == "keep":
        assert keep_freed_memory()
    with initialize_config_dir(config_dir=sys.argv[1], version_base="1.3"):
        # 2048 rays x 40 samples: the grid's corner tensors exceed glibc's 32 MiB mmap threshold
        cfg = compose("config", overrides=["dataset=analytic/tiny", "schedule=smoke", "schedule.rays_per_batch=2048",
                                           "geometry=hybrid", "nc=off", "sampler=random"])
    torch.manual_seed(0)
    dm = instantiate(cfg.dataset)
    dm.setup("fit")
    system = instantiate(cfg.system)
    optimizer = system.optimizer()
    losses = []
    for step in range(3):
        batch = dm.training_batch(step, cfg.schedule.max_steps)
        loss = system.compute_losses(system.render(batch["rays_o"], batch["rays_d"], training=True), batch)["total"]
        optimizer.zero_grad(set_to_none=True)
        system.backward(loss)
        optimizer.step()
        losses.append(loss.item())
    digest = hashlib.sha256(b"".join(p.detach().numpy().tobytes() for p in system.parameters())).hexdigest()
    print(json.dumps({"losses": losses, "parameters": digest}))
"""


@needs_glibc
def test_training_is_bit_identical_with_freed_memory_kept():
    plain = run_script(TRAIN_STEPS, str(CONF_DIR), "plain")
    kept = run_script(TRAIN_STEPS, str(CONF_DIR), "keep")
    assert kept == plain


def test_a_run_keeps_freed_memory_unless_configured_off(monkeypatch, tiny_cfg):
    calls = []
    monkeypatch.setattr(train, "keep_freed_memory", lambda: calls.append(1) or True)
    monkeypatch.setattr(train, "flush_denormals", lambda enabled: True)  # leave this process's float mode alone
    train.apply_machine_settings(tiny_cfg().machine)
    assert calls == [1]
    train.apply_machine_settings(tiny_cfg(["machine.keep_freed_memory=false"]).machine)
    assert calls == [1]


def test_elsewhere_than_glibc_nothing_changes(monkeypatch):
    monkeypatch.setattr(platform, "libc_ver", lambda: ("", ""))
    assert keep_freed_memory() is False
