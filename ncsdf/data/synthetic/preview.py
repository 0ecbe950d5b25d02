"""Contact sheet of a generated scene: rgb | GT normal | prior normal | prior angular error."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

ERROR_RANGE_DEG = 45.0  # the error panel maps 0..45 degrees onto the colour map


def _normal_rgb(n: np.ndarray) -> np.ndarray:
    return np.clip((n * 0.5 + 0.5) * 255.0, 0, 255).astype(np.uint8)


def contact_sheet(rgbs: list[np.ndarray], gt_normals: list[np.ndarray], prior_normals: list[np.ndarray],
                  errors_deg: list[np.ndarray], min_panel_width: int = 240) -> np.ndarray:
    """An (rows*H', 4*W', 3) uint8 RGB sheet, one row per view, panels upscaled by nearest neighbour."""
    h, w = rgbs[0].shape[:2]
    f = max(1, int(np.ceil(min_panel_width / w)))
    rows = []
    for rgb, gn, pn, err in zip(rgbs, gt_normals, prior_normals, errors_deg):
        err8 = np.clip(err / ERROR_RANGE_DEG * 255.0, 0, 255).astype(np.uint8)
        err_rgb = cv2.cvtColor(cv2.applyColorMap(err8, cv2.COLORMAP_MAGMA), cv2.COLOR_BGR2RGB)
        panels = [np.clip(rgb * 255.0, 0, 255).astype(np.uint8), _normal_rgb(gn), _normal_rgb(pn), err_rgb]
        panels = [cv2.resize(p, (w * f, h * f), interpolation=cv2.INTER_NEAREST) for p in panels]
        cv2.putText(panels[3], f"mean {err.mean():.1f} deg", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        rows.append(np.concatenate(panels, axis=1))
    header = np.full((24, rows[0].shape[1], 3), 255, np.uint8)
    for k, label in enumerate(["rgb", "GT normal", "prior normal", f"prior error 0-{ERROR_RANGE_DEG:.0f} deg"]):
        cv2.putText(header, label, (k * w * f + 6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([header] + rows, axis=0)


def write_contact_sheet(path: Path, *panels: list[np.ndarray]) -> Path:
    sheet = contact_sheet(*panels)
    cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return path
