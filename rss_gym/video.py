"""Writing rollout videos with the instruction drawn on the frames: H.264 MP4 (PyAV), which
browsers, GitHub and TensorBoard play."""

from __future__ import annotations

import textwrap
from pathlib import Path

import av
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
    """An H.264 MP4 writer taking RGB frames; ``with VideoWriter(path, fps) as v: v.write(frame)``.

    yuv420p with the index at the front (``+faststart``), as browsers need; an odd frame size is
    padded by one pixel (the format needs even sizes). One encoder thread; the bitstream can still
    differ by a few bytes between processes (x264's rate control is floating point, and a
    process's floating-point mode can change, e.g. after an EGL render).
    """

    def __init__(self, path: str | Path, fps: int = 25):
        self.path, self.fps = Path(path), fps
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.frames = 0
        self._container = self._stream = None

    def write(self, frame: np.ndarray) -> None:
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"a video frame is H x W x 3 RGB, got shape {frame.shape}")
        if self._stream is None:
            h, w = frame.shape[:2]
            self._container = av.open(str(self.path), mode="w", options={"movflags": "+faststart"})
            self._stream = self._container.add_stream("libx264", rate=self.fps)
            self._stream.width, self._stream.height = w + w % 2, h + h % 2
            self._stream.pix_fmt = "yuv420p"
            self._stream.codec_context.options = {"crf": "20", "preset": "fast", "threads": "1"}
        h, w = self._stream.height, self._stream.width
        if frame.shape[:2] != (h, w):
            if frame.shape[0] > h or frame.shape[1] > w or h - frame.shape[0] > 1 or w - frame.shape[1] > 1:
                raise ValueError(f"frame of size {frame.shape[:2]} in a video of size {(h, w)}")
            frame = np.pad(frame, ((0, h - frame.shape[0]), (0, w - frame.shape[1]), (0, 0)), mode="edge")
        for packet in self._stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        if self._container is not None:
            for packet in self._stream.encode():  # flush the encoder
                self._container.mux(packet)
            self._container.close()
            self._container = self._stream = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
