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
    with pytest.raises(UserError, match="folder without images"):
        VideoSource(str(tmp_path))
    with pytest.raises(UserError, match="frame rate"):
        VideoSource(str(text), fps=0.0)


def _frames_folder(video, folder, names=lambda i: f"frame_{i + 1}.png"):
    import cv2

    folder.mkdir()
    frames = [f for _, f in VideoSource(video).frames()]
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / names(i)), f)
    (folder / "notes.txt").write_text("not a frame")
    return frames


@pytest.mark.parametrize("threaded", [False, True])
def test_a_folder_of_images_reads_as_its_video_in_natural_name_order(small_video, tmp_path, threaded):
    frames = _frames_folder(small_video, tmp_path / "seq")  # frame_1 .. frame_40: frame_10 after frame_9
    folder = VideoSource(str(tmp_path / "seq"))
    assert folder.info.size == (160, 120) and len(folder) == 40
    assert folder.fps_assumed and folder.info.fps == 25.0
    got = list(folder.frames(threaded=threaded))
    assert [i for i, _ in got] == list(range(40))
    assert all(np.array_equal(f, frames[i]) for i, f in got)
    assert [i for i, _ in VideoSource(str(tmp_path / "seq")).frames(stride=7)] == [0, 7, 14, 21, 28, 35]
    given = VideoSource(str(tmp_path / "seq"), fps=7)
    assert given.info.fps == 7.0 and not given.fps_assumed
    assert VideoSource(small_video, fps=7).info.fps == 7.0  # a container's wrong rate can be overridden


@pytest.mark.parametrize("threaded", [False, True])
def test_a_folder_with_an_odd_image_is_a_user_error_where_it_is_read(small_video, tmp_path, threaded):
    import cv2

    _frames_folder(small_video, tmp_path / "seq", names=lambda i: f"{i:03d}.jpg")
    cv2.imwrite(str(tmp_path / "seq" / "020.jpg"), np.zeros((60, 80, 3), np.uint8))
    with pytest.raises(UserError, match="020.jpg is 80x60, the folder's first is 160x120"):
        for _ in VideoSource(str(tmp_path / "seq")).frames(threaded=threaded):
            pass
    (tmp_path / "seq" / "020.jpg").write_bytes(b"broken")
    with pytest.raises(UserError, match="020.jpg is not an image"):
        for _ in VideoSource(str(tmp_path / "seq")).frames(threaded=threaded):
            pass
