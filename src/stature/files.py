"""Writing output files so that a failure never leaves a partial one behind."""

from __future__ import annotations

import json
import os
import tempfile


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _umask()  # read once: os.umask can only be read by setting it


def temporary_beside(path: str, suffix: str = ".tmp") -> tuple[int, str]:
    """A new temporary file (descriptor, path) in the folder of ``path`` (made if missing), to be
    moved onto ``path`` when complete. Its permissions are those of a file created there plainly
    (0666 less the umask, e.g. 0644), not mkstemp's private 0600: a RESULT.json that other
    analysts on the machine could not read would be a surprise."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".stature-", suffix=suffix, dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
    except OSError:  # a file system without permissions (some network shares): leave them
        pass
    return fd, tmp


def check_outputs(outputs: dict, inputs: dict) -> None:
    """Refuse, before any work, an output that would replace one of the user's inputs or another
    output, or that names a folder: ``outputs`` and ``inputs`` map a flag or a name (as the user
    knows it: ``--output``, ``the video``) to a path or None. A :class:`UserError` in one line."""
    from .errors import UserError

    given = {flag: path for flag, path in outputs.items() if path}
    for flag, path in given.items():
        if os.path.isdir(path):
            raise UserError(f"{flag} {path} is a folder: give the file to write")
        above = os.path.dirname(os.path.abspath(path))
        while not os.path.exists(above) and os.path.dirname(above) != above:
            above = os.path.dirname(above)
        if not os.path.isdir(above):
            raise UserError(f"{flag} {path}: {above} is a file, not a folder")
        try:  # found now, not after an hour of video
            fd, tmp = temporary_beside(path)
            os.close(fd)
            os.unlink(tmp)
        except OSError as err:
            raise UserError(f"{flag} {path}: cannot write there ({err.strerror or err})") from None
        for name, source in inputs.items():
            if source and _same_file(path, source):
                raise UserError(f"{flag} {path} is {name}: writing there would replace it; give another file name")
    flags = list(given)
    for i, a in enumerate(flags):
        for b in flags[i + 1:]:
            if _same_file(given[a], given[b]):
                raise UserError(f"{a} and {b} are the same file ({given[a]}): give each its own")


def _same_file(a: str, b: str) -> bool:
    if os.path.exists(a) and os.path.exists(b):
        return os.path.samefile(a, b)
    return os.path.realpath(os.path.abspath(a)) == os.path.realpath(os.path.abspath(b))


def write_text_atomic(path: str, text: str) -> None:
    fd, tmp = temporary_beside(path)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path: str, data) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")
