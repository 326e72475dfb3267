"""HDF5 results (h5py). Files are written to a temporary name in the same folder and
renamed at the end, so a failure never leaves a half-written file nor destroys an
existing one."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import h5py
import numpy as np

__all__ = ["write_h5", "read_h5", "write_json", "write_text", "atomic_savefig"]


def _put(group, key, value):
    if isinstance(value, dict):
        sub = group.create_group(key)
        for k, v in value.items():
            _put(sub, str(k), v)
    elif isinstance(value, str):
        group.attrs[key] = value
    elif isinstance(value, (list, tuple)) and value and all(isinstance(x, str) for x in value):
        group.create_dataset(key, data=np.asarray(value, dtype=h5py.string_dtype()))
    elif isinstance(value, (list, tuple)) and value and all(isinstance(x, dict) for x in value):
        group.attrs[key] = json.dumps(value)
    elif value is None:
        group.attrs[key] = h5py.Empty("f8")  # an HDF5 null attribute: read back as None
    else:
        group.create_dataset(key, data=np.asarray(value))


def _atomic_write(path, suffix, write):
    """Call ``write(tmp)`` on a temporary file in the directory of ``path``, then rename
    it onto ``path``: an interrupted write never leaves a truncated file there."""
    if not str(path).strip() or Path(path).is_dir():
        raise ValueError(f"an output file name is needed; got {str(path)!r} (empty or a folder)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return str(path)


def write_h5(path, tree: dict):
    """Write a nested dict (arrays, numbers, strings, lists of strings/dicts) to HDF5, atomically.

    Dicts become groups, strings and None (an HDF5 null attribute) become attributes, lists of strings become string datasets, lists of dicts become JSON
    attributes, and everything else a dataset (``np.asarray`` of the value).

    Args:
        path: output file path (its folder is created if needed).
        tree: the nested dict to write.

    Returns:
        The path written, as a string.
    """
    def write(tmp):
        with h5py.File(tmp, "w") as f:
            for k, v in tree.items():
                _put(f, k, v)

    return _atomic_write(path, ".h5.tmp", write)


def _get(obj):
    out = {}
    for k, v in obj.attrs.items():
        s = v.decode() if isinstance(v, bytes) else v
        if isinstance(s, h5py.Empty):
            s = None
        elif isinstance(s, str) and s.startswith("[{"):
            s = json.loads(s)
        out[k] = s
    if isinstance(obj, h5py.Group):
        for k, v in obj.items():
            if isinstance(v, h5py.Group):
                out[k] = _get(v)
            else:
                d = v[()]
                if isinstance(d, np.ndarray) and d.dtype.kind == "O":
                    d = [x.decode() if isinstance(x, bytes) else x for x in d]
                out[k] = d
    return out


def read_h5(path):
    """Read an HDF5 file written by :func:`write_h5` back into a nested dict.

    Attributes and datasets of a group become keys of one dict; JSON attributes (lists
    of dicts) are decoded and string datasets become lists of str. None comes back as
    None (files written before None was stored as a null attribute hold the string
    "None" there, which comes back as that string).

    Args:
        path: the HDF5 file.

    Returns:
        The nested dict.
    """
    if not Path(path).is_file():
        raise ValueError(f"no such results file: {path}")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ValueError(f"{path} is not a readable HDF5 results file ({str(e).splitlines()[0]})") from None
    with f:
        return _get(f)


def atomic_savefig(fig, path, dpi=120):
    """Save a matplotlib figure through a temporary file in the same directory and a
    rename, so that an interrupted save never leaves a truncated PNG at ``path``.

    Args:
        fig: the matplotlib figure.
        path: output path; its suffix sets the format (PNG when it has none).
        dpi: resolution in dots per inch.

    Returns:
        The path written, as a string.
    """
    suffix = Path(path).suffix
    return _atomic_write(path, suffix + ".tmp",
                         lambda tmp: fig.savefig(tmp, dpi=dpi, format=suffix.lstrip(".") or "png"))


def write_text(path, text: str):
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, then a
    rename): an interrupted write leaves the previous file or none, never a truncated one.

    Args:
        path: output path (its folder is created if needed).
        text: the text to write (UTF-8).

    Returns:
        The path written, as a string.
    """
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    return _atomic_write(path, Path(path).suffix + ".tmp", write)


def write_json(path, obj, indent=1):
    """Write ``obj`` as JSON to ``path`` atomically (see :func:`write_text`).

    Args:
        path: output path.
        obj: a JSON-serialisable object.
        indent: indentation of the JSON text.

    Returns:
        The path written, as a string.
    """
    return write_text(path, json.dumps(obj, indent=indent))
