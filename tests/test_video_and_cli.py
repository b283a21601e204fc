import cv2
import numpy as np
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


def test_cli_rejects_unknown_suite():
    result = CliRunner().invoke(main, ["experts", "--suites", "kitchen"])
    assert result.exit_code != 0 and "valid suites" in str(result.exception)
