import av
import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from rss_gym.cli import main
from rss_gym.video import VideoWriter, caption


def test_caption_draws_text_and_video_round_trips(tmp_path):
    frame = np.full((96, 128, 3), 200, np.uint8)
    out = caption(frame, "put the red cube on the plate")
    assert out.shape == frame.shape and not np.array_equal(out[:20], frame[:20])
    assert np.array_equal(out[60:], frame[60:])
    path = tmp_path / "v.mp4"
    with VideoWriter(path) as v:
        for _ in range(7):
            v.write(out)
    cap = cv2.VideoCapture(str(path))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 7


def test_videos_are_h264_that_browsers_play(tmp_path):
    rng = np.random.default_rng(0)
    frames = [caption(rng.integers(0, 255, (65, 97, 3), dtype=np.uint8), f"frame {i}") for i in range(5)]
    path = tmp_path / "v.mp4"
    with VideoWriter(path, fps=25) as v:
        for f in frames:
            v.write(f)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.codec_context.pix_fmt == "yuv420p"
        assert (stream.width, stream.height) == (98, 66)  # padded to even sizes
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    assert len(decoded) == 5
    assert np.abs(decoded[2][:65, :97].astype(int) - frames[2]).mean() < 40  # the same picture, lossy
    head = path.read_bytes()[:4096]
    assert head.find(b"moov") != -1 and head.find(b"moov") < max(head.find(b"mdat"), 4096)  # faststart
    with pytest.raises(ValueError, match="frame of size"), VideoWriter(tmp_path / "bad.mp4") as v:
        v.write(frames[0])
        v.write(np.zeros((10, 10, 3), np.uint8))


def test_demo_command_writes_a_video_per_suite(tmp_path):
    result = CliRunner().invoke(
        main, ["demo", "--out", str(tmp_path), "--suites", "goal,long", "--tasks-per-suite", "1", "--size", "96"]
    )
    assert result.exit_code == 0, result.output
    for suite in ("goal", "long"):
        path = tmp_path / f"{suite}.mp4"
        assert str(path) in result.output and "1/1 expert episodes succeeded" in result.output
        cap = cv2.VideoCapture(str(path))
        ok, frame = cap.read()
        assert ok and frame.shape == (96, 96, 3)


def test_experts_command_prints_a_table(tmp_path):
    out = tmp_path / "t.md"
    result = CliRunner().invoke(main, ["experts", "--suites", "goal", "--episodes", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "| goal_07 | press the button | 1/1 (100%)" in out.read_text()
