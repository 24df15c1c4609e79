"""Files a user hands to a command: their text, and the outputs that must not be them.

:func:`decode_text`: input files (scene, sweep, fit data) must be UTF-8 (TOML requires
it); anything else is a one-line error naming the file, the byte offset, line and column
of the first bad byte, never silently replaced characters.

:func:`check_outputs`, used by every command, that no file it writes is a file it reads.
A command names its outputs (every file it may create or replace, including sidecars,
lock and temporary files) and its inputs (each with what it is: "the sweep file", "its
base scene", ...).  :func:`check_outputs` refuses, with one line, any output that is an
input: the same path once symbolic links and ``..`` are resolved, or the same file under
another name (a hard link, a bind mount: same device and inode).  ``--force`` never
overrides it: --force replaces old results, never the command's own inputs.
"""
from __future__ import annotations

import os
from typing import Any, Iterable, Mapping, Optional, Union

__all__ = ["NotUTF8", "OutputIsInput", "check_outputs", "decode_text", "same_file"]


class NotUTF8(ValueError):
    """An input file that is not UTF-8 text (a one-line message naming the byte)."""


def decode_text(raw: bytes, label: str, what: str, strip_bom: bool = False) -> str:
    """``raw`` decoded as UTF-8, else :class:`NotUTF8` naming ``label`` (the file), ``what``
    it is, and where the first undecodable byte is.  ``strip_bom``: a leading UTF-8 byte
    order mark is dropped (CSV files from spreadsheets carry one)."""
    try:
        return raw.decode("utf-8-sig" if strip_bom else "utf-8")
    except UnicodeDecodeError as exc:
        at = exc.start
        line = raw.count(b"\n", 0, at) + 1
        column = at - (raw.rfind(b"\n", 0, at) + 1) + 1
        raise NotUTF8(f"{label}: the {what} is not UTF-8 text: byte 0x{raw[at]:02x} at offset "
                      f"{at} (line {line}, column {column}); save it as UTF-8") from None


class OutputIsInput(ValueError):
    """An output of a command would overwrite one of its inputs (a one-line message)."""


def _identity(path):
    """(device, inode) of an existing file (following symbolic links), else None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def same_file(a: Union[str, os.PathLike[str]], b: Union[str, os.PathLike[str]]) -> bool:
    """True if paths ``a`` and ``b`` name one file: equal after resolving symbolic links,
    or (both existing) the same device and inode."""
    a, b = os.fspath(a), os.fspath(b)
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    ia = _identity(a)
    return ia is not None and ia == _identity(b)


def check_outputs(outputs: Iterable[Optional[Union[str, os.PathLike[str]]]],
                  inputs: Union[Mapping[Any, str], Iterable[Optional[Union[str, os.PathLike[str]]]]],
                  command: str) -> None:
    """Raise :class:`OutputIsInput` if one of ``outputs`` (paths) is one of ``inputs``
    ({path: what it is}, or paths); ``command`` names the command in the message."""
    if not isinstance(inputs, dict):
        inputs = {p: "an input" for p in inputs}
    ins = [(os.fspath(p), what) for p, what in inputs.items() if p is not None and os.fspath(p)]
    for out in outputs:
        if out is None or not os.fspath(out):
            continue
        out = os.fspath(out)
        for path, what in ins:
            if same_file(out, path):
                also = "" if os.path.basename(out) == os.path.basename(path) else f" ({path})"
                raise OutputIsInput(f"{command}: output {out} is {what}{also}, which it reads; "
                                    "choose another output name (no option overwrites an "
                                    "input)")
