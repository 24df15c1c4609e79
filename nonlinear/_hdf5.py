"""HDF5 file plumbing shared by the trajectory writers and readers.

* :data:`LIBVER`: the file-format bounds every writer uses.  ``libver="latest"`` under
  h5py 3.16 (HDF5 2.0) writes layout messages that HDF5 1.10-1.14 (ParaView, MATLAB,
  VisIt, h5dump, the vtk wheel) cannot decode; ("v110", "v110") keeps SWMR.
* :func:`check_hdf5_file`: cheap structural checks *before* HDF5 sees a file, so that a
  truncated or foreign file fails at once with a message naming it.  HDF5's SWMR reader
  skips the truncation check and then retries unreadable metadata for minutes,
  uninterruptibly; we only ever use it on files that pass this check.
* :func:`open_for_reading`: plain read, or SWMR read for a file whose writer was killed
  inside an append (HDF5 then refuses plain readers until the file is repaired).
* :class:`WriterLock`: one writing process per file, released when the process dies.
* :func:`reserve_space`: room on the disk for the next write, claimed before HDF5 writes,
  so a full disk is a clean error and never a half-written HDF5 structure (HDF5 2.0
  crashes the process when a write fails inside its metadata cache).
"""
from __future__ import annotations

import contextlib
import errno
import os
import struct

__all__ = ["LIBVER", "HDF5FileError", "check_hdf5_file", "open_for_reading", "WriterLock",
           "WriterBusy", "reserve_space", "writer_alive", "KILLED_WRITER_HINT",
           "clear_status_flags", "status_flags", "open_swmr_writer", "lookup3",
           "direct_chunk_layout", "compress_chunk", "writer_pid", "live_writer_phrase"]

#: file-format bounds of every file we write (readable by HDF5 >= 1.10, SWMR-capable)
LIBVER = ("v110", "v110")

_SIGNATURE = b"\x89HDF\r\n\x1a\n"

KILLED_WRITER_HINT = ("its writer was killed while writing it, so HDF5 tools other than "
                      "counterbend refuse it until `counterbend repair {path}` is run")


class HDF5FileError(ValueError):
    """A file that is missing, not HDF5, truncated or unreadable (message names it)."""


class WriterBusy(ValueError):
    """Another live process is writing the file."""


def _superblock_end_of_file(head: bytes, offset: int):
    """(base address, end-of-file address) from the superblock found at ``offset``."""
    ver = head[offset + 8]
    if ver in (0, 1):
        size_off = head[offset + 13]
        pos = offset + 24 + (4 if ver == 1 else 0)
    elif ver in (2, 3):
        size_off = head[offset + 9]
        pos = offset + 12
    else:
        raise ValueError(f"unknown HDF5 superblock version {ver}")
    fmt = {2: "<H", 4: "<I", 8: "<Q"}.get(size_off)
    if fmt is None:
        raise ValueError(f"unsupported HDF5 offset size {size_off}")
    need = pos + 3 * size_off
    if len(head) < need:
        raise ValueError("superblock cut short")
    base = struct.unpack_from(fmt, head, pos)[0]
    # v0/1: base, free-space, EOF, driver; v2/3: base, extension, EOF, root
    eof = struct.unpack_from(fmt, head, pos + 2 * size_off)[0]
    return base, eof


M = 0xFFFFFFFF


def _rot(x, k):
    return ((x << k) | (x >> (32 - k))) & M


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle``: the checksum of HDF5's v2/v3 superblocks."""
    n = len(data)
    a = b = c = (0xDEADBEEF + n + initval) & M
    i = 0
    while n - i > 12:
        a = (a + int.from_bytes(data[i:i + 4], "little")) & M
        b = (b + int.from_bytes(data[i + 4:i + 8], "little")) & M
        c = (c + int.from_bytes(data[i + 8:i + 12], "little")) & M
        a = (a - c) & M
        a ^= _rot(c, 4)
        c = (c + b) & M
        b = (b - a) & M
        b ^= _rot(a, 6)
        a = (a + c) & M
        c = (c - b) & M
        c ^= _rot(b, 8)
        b = (b + a) & M
        a = (a - c) & M
        a ^= _rot(c, 16)
        c = (c + b) & M
        b = (b - a) & M
        b ^= _rot(a, 19)
        a = (a + c) & M
        c = (c - b) & M
        c ^= _rot(b, 4)
        b = (b + a) & M
        i += 12
    tail = data[i:]
    if not tail:
        return c
    tail = tail + bytes(12 - len(tail))
    a = (a + int.from_bytes(tail[0:4], "little")) & M
    b = (b + int.from_bytes(tail[4:8], "little")) & M
    c = (c + int.from_bytes(tail[8:12], "little")) & M
    c ^= b
    c = (c - _rot(b, 14)) & M
    a ^= c
    a = (a - _rot(c, 11)) & M
    b ^= a
    b = (b - _rot(a, 25)) & M
    c ^= b
    c = (c - _rot(b, 16)) & M
    a ^= c
    a = (a - _rot(c, 4)) & M
    b ^= a
    b = (b - _rot(a, 14)) & M
    c ^= b
    c = (c - _rot(b, 24)) & M
    return c


#: superblock status flags (HDF5 >= 1.10): open for writing, open for SWMR writing
FLAG_WRITE, FLAG_SWMR_WRITE = 0x01, 0x04


def _superblock(path):
    """(offset, raw 64 bytes) of the superblock of a checked HDF5 file."""
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        offset = 0
        while offset + 8 <= size:
            fh.seek(offset)
            head = fh.read(64)
            if head[:8] == _SIGNATURE:
                return offset, head
            offset = 512 if offset == 0 else 2 * offset
    raise HDF5FileError(f"{path}: not an HDF5 file")


def status_flags(path) -> int:
    """The superblock's file-consistency flags (0 for superblocks older than v3)."""
    _, head = _superblock(path)
    return head[11] if head[8] == 3 else 0


def _cleared_superblock(path):
    """(offset, patched superblock) with the status flags cleared and the end-of-file
    address raised to the file's size, as ``h5clear -s --increment`` does: a writer
    killed mid-append may have written data past the recorded end."""
    offset, head = _superblock(path)
    if head[8] != 3:
        raise HDF5FileError(f"{path}: superblock version {head[8]} has no status flags")
    size_off = head[9]
    fmt = {4: "<I", 8: "<Q"}[size_off]
    n = 12 + 4 * size_off              # bytes covered by the checksum
    sb = bytearray(head[:n + 4])
    sb[11] = 0
    base = struct.unpack_from(fmt, sb, 12)[0]
    eof_at = 12 + 2 * size_off
    eoa = struct.unpack_from(fmt, sb, eof_at)[0]
    struct.pack_into(fmt, sb, eof_at, max(eoa, os.path.getsize(path) - base))
    struct.pack_into("<I", sb, n, lookup3(bytes(sb[:n])))
    return offset, bytes(sb)


def clear_status_flags(path) -> None:
    """Mark a file whose writer died as closed (in place, one write of the superblock)."""
    offset, sb = _cleared_superblock(path)
    fd = os.open(path, os.O_RDWR)
    try:
        os.pwrite(fd, sb, offset)
        os.fsync(fd)
    finally:
        os.close(fd)


def check_hdf5_file(path) -> None:
    """Raise HDF5FileError unless ``path`` is a regular, complete HDF5 file."""
    path = os.fspath(path)
    if not path:
        raise HDF5FileError("the file name is empty")
    if not os.path.exists(path):
        raise HDF5FileError(f"{path}: no such file")
    if os.path.isdir(path):
        raise HDF5FileError(f"{path}: is a directory, not a trajectory file")
    try:
        size = os.path.getsize(path)
        head = b""
        with open(path, "rb") as fh:
            offset = 0
            while offset + 8 <= size:        # superblock at 0, or after a user block
                fh.seek(offset)
                head = fh.read(64)
                if head[:8] == _SIGNATURE:
                    break
                offset = 512 if offset == 0 else 2 * offset
    except OSError as exc:
        raise HDF5FileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if size == 0:
        raise HDF5FileError(f"{path}: the file is empty")
    if head[:8] != _SIGNATURE:
        raise HDF5FileError(f"{path}: not an HDF5 file")
    try:
        base, eof = _superblock_end_of_file(head, 0)
    except (ValueError, IndexError, struct.error) as exc:
        raise HDF5FileError(f"{path}: damaged HDF5 superblock ({exc})") from None
    if eof != 0xFFFFFFFFFFFFFFFF and base + eof > size:
        raise HDF5FileError(f"{path}: the file is truncated ({size} of {base + eof} bytes); "
                            "it cannot be read")


def open_for_reading(path):
    """(h5py.File, killed_writer) after :func:`check_hdf5_file`.

    ``killed_writer`` is True when the file was left marked open by a writer killed inside
    an append; it is then read through HDF5's SWMR reader, which accepts such files.
    """
    import h5py

    path = os.fspath(path)
    check_hdf5_file(path)
    try:
        return h5py.File(path, "r"), False
    except BlockingIOError:
        raise HDF5FileError(f"{path}: another process holds it locked for writing; "
                            "try again when it has finished") from None
    except OSError as exc:
        if "already open for write" not in str(exc):
            raise HDF5FileError(f"{path}: not a readable HDF5 file ({_reason(exc)})") from None
    try:
        if status_flags(path) & FLAG_SWMR_WRITE:
            return h5py.File(path, "r", swmr=True), True
        # killed while open for ordinary writing: SWMR readers refuse it too; read an
        # in-memory image whose flags are cleared, leaving the file itself untouched
        import io
        offset, sb = _cleared_superblock(path)
        with open(path, "rb") as fh:
            image = bytearray(fh.read())
        image[offset:offset + len(sb)] = sb
        return h5py.File(io.BytesIO(bytes(image)), "r"), True
    except (OSError, KeyError) as exc:
        raise HDF5FileError(f"{path}: not a readable HDF5 file ({_reason(exc)})") from None


def open_swmr_writer(path):
    """An h5py.File opened for writing directly in SWMR mode.

    Opening "r+" and then switching ``swmr_mode`` on leaves a window in which the file is
    marked open for ordinary writing; a kill there leaves a file that even SWMR readers
    refuse.  Opened this way, a kill at any moment of an append leaves a file that SWMR
    readers (and, after :func:`clear_status_flags`, every reader) open.
    """
    import h5py

    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_V110, h5py.h5f.LIBVER_V110)
    fid = h5py.h5f.open(os.fsencode(path), h5py.h5f.ACC_RDWR | h5py.h5f.ACC_SWMR_WRITE, fapl=fapl)
    return h5py.File(fid)


#: HDF5's filter identifiers (H5Zpublic.h) of the pipeline :func:`compress_chunk` reproduces
_FILTER_DEFLATE, _FILTER_SHUFFLE = 1, 2


def direct_chunk_layout(ds):
    """(frames per chunk, deflate level) of a dataset whose chunks :func:`compress_chunk`
    can build, else None: float64, chunked along its first axis only (whole frames per
    chunk), filters exactly shuffle then deflate (what :class:`.h5md.H5MDWriter` creates)."""
    import h5py
    import numpy as np

    if ds.chunks is None or ds.dtype != np.dtype("<f8") or tuple(ds.chunks[1:]) != ds.shape[1:]:
        return None
    dcpl = ds.id.get_create_plist()
    if dcpl.get_layout() != h5py.h5d.CHUNKED or dcpl.get_nfilters() != 2:
        return None
    first, second = dcpl.get_filter(0), dcpl.get_filter(1)
    if first[0] != _FILTER_SHUFFLE or second[0] != _FILTER_DEFLATE or len(second[2]) != 1:
        return None
    return int(ds.chunks[0]), int(second[2][0])


def compress_chunk(frames, chunk_frames, level):
    """The bytes HDF5 stores for one chunk of ``chunk_frames`` frames holding ``frames``
    (fewer at the end of a dataset: the rest is padding no reader sees), through its
    shuffle (byte transposition, element size 8) and deflate (zlib) filters; written with
    ``write_direct_chunk`` (filter mask 0).  Done before the file is opened, so the time
    the file is open for an append is only the time to write these bytes."""
    import zlib

    import numpy as np

    frames = np.asarray(frames, dtype="<f8")
    full = np.zeros((chunk_frames,) + frames.shape[1:], dtype="<f8")
    full[:frames.shape[0]] = frames
    shuffled = full.reshape(-1).view(np.uint8).reshape(-1, 8).T.tobytes()
    return zlib.compress(shuffled, level)


def _reason(exc):
    text = str(exc)
    # h5py prefixes "Unable to synchronously open file (...)"; keep the part that says why
    if "(" in text and text.endswith(")"):
        text = text[text.index("(") + 1:-1]
    return text


@contextlib.contextmanager
def deferred_interrupt():
    """Hold back Ctrl-C (SIGINT) until the block is done, then raise KeyboardInterrupt.

    An append interrupted half-way leaves datasets of different lengths; the run then
    finishes its file from a consistent state instead.  Outside the main thread (where
    signal handlers cannot be set) the block runs as it is.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught and previous is signal.default_int_handler:
        raise KeyboardInterrupt
    if callable(previous):
        for signum in caught:          # each press, as it would have been seen: a second
            previous(signum, None)     # one may mean "leave now"


def lock_path(path) -> str:
    return os.fspath(path) + ".lock"


class WriterLock:
    """An exclusive ``flock`` on ``<file>.lock`` for the lifetime of one writer.

    The kernel drops the lock when its process dies, so a killed run never locks the
    file for good; the stale ``.lock`` file left behind is harmless and reused.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self.lockfile = lock_path(self.path)
        self.fd = None

    def acquire(self):
        import fcntl

        while True:
            try:
                fd = os.open(self.lockfile, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OSError(exc.errno, f"cannot create the lock file: {exc.strerror}",
                              self.lockfile) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                other = _read_pid(fd)
                os.close(fd)
                who = f" (process {other})" if other else ""
                raise WriterBusy(f"{self.path} is being written by another counterbend "
                                 f"run{who}; wait for it or choose another output file") from None
            # the lock file may have been removed by a finishing writer between our open
            # and our flock: then we hold a lock on a deleted file; start again
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lockfile).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd
        return self

    def release(self):
        if self.fd is None:
            return
        try:
            os.unlink(self.lockfile)       # while still holding it (see acquire)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


def _read_pid(fd):
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return int(os.read(fd, 32).decode().strip() or 0) or None
    except (OSError, ValueError):
        return None


def writer_alive(path):
    """True if a live process holds the writer lock of ``path``, False if the lock file
    exists but nobody holds it (its writer died), None if there is no lock file."""
    import fcntl

    try:
        fd = os.open(lock_path(path), os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return None
    finally:
        os.close(fd)
    return False


def writer_pid(path):
    """The process id written in the lock file of ``path``, if a live process holds its
    writer lock (None if nobody does, or the id cannot be read)."""
    if writer_alive(path) is not True:
        return None
    try:
        fd = os.open(lock_path(path), os.O_RDONLY)
    except OSError:
        return None
    try:
        return _read_pid(fd)
    finally:
        os.close(fd)


def live_writer_phrase(path):
    """"being written by process N" (or "by another process"), for messages about a file
    whose writer lock is held."""
    pid = writer_pid(path)
    return f"being written by process {pid}" if pid else "being written by another process"


def reserve_space(path, nbytes: int) -> None:
    """Make sure ``nbytes`` more can be written to ``path`` (an existing file).

    The blocks are claimed with ``posix_fallocate`` past the end of the file; HDF5 writes
    into them and trims the file to its real end when it closes it.  Raises OSError
    (ENOSPC, with the file named) when the disk cannot hold them.
    """
    path = os.fspath(path)
    try:
        fd = os.open(path, os.O_RDWR)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror) from None
    try:
        size = os.fstat(fd).st_size
        try:
            os.posix_fallocate(fd, size, int(nbytes))
        except OSError as exc:
            if exc.errno in (errno.EOPNOTSUPP, errno.EINVAL, getattr(errno, "ENOTSUP", -1)):
                _check_free(path, nbytes)   # no fallocate on this file system
            else:
                raise OSError(exc.errno, f"{exc.strerror} (needed {nbytes / 1e6:.2g} MB "
                                         "more)") from None
    finally:
        os.close(fd)


def _check_free(path, nbytes):
    st = os.statvfs(os.path.dirname(os.path.abspath(path)))
    free = st.f_bavail * st.f_frsize
    if free < nbytes:
        raise OSError(errno.ENOSPC, f"No space left on device ({free / 1e6:.2g} MB free, "
                                    f"needed {nbytes / 1e6:.2g} MB)")


def check_free_space(path, nbytes: int) -> None:
    """Raise OSError (ENOSPC) if the folder of ``path`` has less than ``nbytes`` free."""
    _check_free(path, nbytes)
