"""Pictures a person looks at: red-cyan anaglyph of the eyes, saliency map as a colour image.

Pure numpy + OpenCV (no rclpy), so the visualizer node, the Foxglove bridge and the offline
report draw the same images.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["anaglyph", "saliency_image"]

_CURRENT_COLOUR = (255, 255, 255)  # RGB
_NEXT_COLOUR = (0, 255, 0)


def _grey(name: str, image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 2 or img.dtype != np.uint8:
        msg = f"expected {name} as a uint8 (H, W) image, got {img.dtype} {img.shape}"
        raise ValueError(msg)
    return img


def anaglyph(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Red-cyan anaglyph: left eye in red, right eye in green and blue.

    Where the eyes are verged on a surface its two views coincide and look grey through red-cyan
    glasses (or without them); a vergence error shows as red/cyan double edges.

    Parameters
    ----------
    left, right : (H, W) uint8 images of equal shape.

    Returns
    -------
    (H, W, 3) uint8 RGB.
    """
    lft, rgt = _grey("left", left), _grey("right", right)
    if lft.shape != rgt.shape:
        msg = f"expected eyes of equal shape, got {lft.shape} and {rgt.shape}"
        raise ValueError(msg)
    return np.stack([lft, rgt, rgt], axis=-1)


def saliency_image(
    saliency: np.ndarray,
    *,
    current: tuple[float, float] | None = None,
    next_target: tuple[float, float] | None = None,
    radius: int = 8,
) -> np.ndarray:
    """The saliency map as a colour (jet) image with the current and next fixation marked.

    The map is scaled to its own 0..max range because only where it is high matters for the
    saccade (Eq. 19 normalises it to a distribution). The current fixation is a white cross, the
    next target a green circle.

    Parameters
    ----------
    saliency : (H, W) finite float map, >= 0.
    current, next_target : (row, col) pixels, or None to leave out.
    radius : marker size in pixels.

    Returns
    -------
    (H, W, 3) uint8 RGB.
    """
    s = np.asarray(saliency, dtype=np.float32)
    if s.ndim != 2 or not np.all(np.isfinite(s)):
        msg = f"expected a finite (H, W) saliency map, got shape {s.shape}"
        raise ValueError(msg)
    lo, hi = float(s.min()), float(s.max())
    scaled = (s - lo) / (hi - lo) if hi > lo else np.zeros_like(s)
    grey = np.round(scaled * 255.0).astype(np.uint8)
    rgb = cv2.cvtColor(cv2.applyColorMap(grey, cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)
    if current is not None:
        centre = (round(current[1]), round(current[0]))
        cv2.drawMarker(rgb, centre, _CURRENT_COLOUR, cv2.MARKER_CROSS, 2 * radius, 2)
    if next_target is not None:
        centre = (round(next_target[1]), round(next_target[0]))
        cv2.circle(rgb, centre, radius, _NEXT_COLOUR, 2)
    return rgb
