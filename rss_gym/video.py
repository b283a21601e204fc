"""Writing rollout videos with the instruction drawn on the frames (OpenCV)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import cv2
import numpy as np


def caption(frame: np.ndarray, text: str, color: tuple[int, int, int] = (255, 255, 255)) -> np.ndarray:
    """``frame`` (RGB) with ``text`` word-wrapped on a dark band at the top."""
    h, w = frame.shape[:2]
    scale = max(0.35, w / 900)
    line_h = int(22 * scale / 0.5)
    lines = textwrap.wrap(text, width=max(10, int(w / (11 * scale / 0.5)))) or [""]
    out = frame.copy()
    band = line_h * len(lines) + 8
    out[:band] = (out[:band] * 0.35).astype(np.uint8)
    for i, line in enumerate(lines):
        y = 4 + line_h * (i + 1) - line_h // 4
        cv2.putText(out, line, (6, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)
    return out


class VideoWriter:
    """An MP4 writer taking RGB frames; ``with VideoWriter(path, fps) as v: v.write(frame)``."""

    def __init__(self, path: str | Path, fps: int = 25):
        self.path, self.fps, self._writer = Path(path), fps, None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        if self._writer is None:
            h, w = frame.shape[:2]
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._writer.isOpened():
                raise OSError(f"OpenCV cannot write {self.path}")
        self._writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
