"""Real footage of people for detector/tracker tests, fetched at test time from a registry package
(never committed): OpenCV's sample pedestrian video ``vtest.avi`` (768x576, 795 frames, 10 fps,
an outdoor scene filmed from ~7 m up) from Debian's ``opencv-doc`` package, cached under
``$STATURE_TEST_CACHE`` (default ~/.cache/stature-test)."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import tempfile

import pytest

CACHE = os.environ.get("STATURE_TEST_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "stature-test")
MEMBER = "usr/share/doc/opencv-doc/examples/data/vtest.avi"


def vtest_path() -> str:
    """Path of vtest.avi, downloading Debian's opencv-doc once; skips the test (outside CI) or
    fails it (in CI) when the package cannot be had."""
    target = os.path.join(CACHE, "vtest.avi")
    if os.path.exists(target):
        return target
    os.makedirs(CACHE, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="stature-deb-") as tmp:
        try:
            subprocess.run(["apt-get", "download", "opencv-doc"], cwd=tmp, check=True,
                           capture_output=True, timeout=600)
            debs = glob.glob(os.path.join(tmp, "opencv-doc_*.deb"))
            subprocess.run(["dpkg-deb", "-x", debs[0], os.path.join(tmp, "x")], check=True,
                           capture_output=True, timeout=600)
        except (OSError, subprocess.SubprocessError, IndexError) as err:
            message = f"could not fetch vtest.avi from Debian's opencv-doc: {err}"
            if os.environ.get("CI", "").lower() == "true":
                pytest.fail(message)
            pytest.skip(message)
        shutil.copyfile(os.path.join(tmp, "x", MEMBER), target + ".part")
        os.replace(target + ".part", target)
    return target
