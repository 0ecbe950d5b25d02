"""AnalyticRoomDataModule: the tiny analytic room (ncsdf.data.analytic) for tests and smoke runs."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

from ncsdf.data.analytic import AnalyticRoom, render_analytic_scene
from ncsdf.data.modules.base import SceneDataModule
from ncsdf.data.scene import Scene


class AnalyticRoomDataModule(SceneDataModule):
    """The tiny analytic room; its GT mesh is cached so the evaluator can score runs on it."""

    def __init__(
        self,
        num_views: int = 16,
        width: int = 48,
        height: int = 36,
        seed: int = 0,
        cache_dir: str = "~/.cache/ncsdf/analytic",
        **base_kwargs,
    ) -> None:
        super().__init__(**base_kwargs)
        self.num_views, self.width, self.height, self.seed = num_views, width, height, seed
        self.cache_dir = Path(cache_dir).expanduser()
        self.room = AnalyticRoom()

    def load_scene(self) -> Scene:
        scene = render_analytic_scene(self.room, self.num_views, self.width, self.height, self.seed)
        key = hashlib.sha1(json.dumps({**asdict(self.room), "mesh": "subdivided-4cm"}, sort_keys=True).encode()).hexdigest()[:12]
        gt = self.cache_dir / key / "gt_mesh.ply"
        if not gt.is_file():
            gt.parent.mkdir(parents=True, exist_ok=True)
            self.room.mesh().export(gt)
        scene.gt_mesh_path = gt
        return scene
