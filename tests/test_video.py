"""Video input: readable videos iterate fully (also threaded); bad files give one clear UserError."""

import av
import numpy as np
import pytest

from stature.errors import UserError
from stature.video import VideoSource


@pytest.fixture(scope="module")
def small_video(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "ramp.mp4"
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = 160, 120, "yuv420p"
        for i in range(40):
            frame = av.VideoFrame.from_ndarray(np.full((120, 160, 3), 5 * i, np.uint8), format="bgr24")
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return str(path)


@pytest.mark.parametrize("threaded", [False, True])
def test_frames_in_order_with_stride(small_video, threaded):
    video = VideoSource(small_video)
    assert video.info.size == (160, 120)
    frames = list(video.frames(threaded=threaded))
    assert [i for i, _ in frames] == list(range(40))
    # brightness ramp survives decoding: frames really are distinct and in order
    means = [f.mean() for _, f in frames]
    assert np.all(np.diff(means) > 2)
    assert [i for i, _ in video.frames(threaded=threaded, stride=4)] == list(range(0, 40, 4))


def test_progress_reaches_one(small_video):
    seen = []
    for _ in VideoSource(small_video).frames(progress=seen.append, threaded=True):
        pass
    assert seen[-1] == 1.0 and all(0 <= p <= 1 for p in seen)


def test_bad_inputs(tmp_path):
    with pytest.raises(UserError, match="not found"):
        VideoSource(str(tmp_path / "missing.mp4"))
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(UserError, match="empty"):
        VideoSource(str(empty))
    text = tmp_path / "notes.mp4"
    text.write_text("this is not a video\n" * 100)
    with pytest.raises(UserError, match="video"):
        VideoSource(str(text))
    with pytest.raises(UserError, match="directory"):
        VideoSource(str(tmp_path))
