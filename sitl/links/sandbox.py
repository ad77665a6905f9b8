"""A vehicle's file system as a file-transfer service sees it: one root directory, paths
resolved inside it, and open-file sessions with size limits.  No protocol here (MAVLink FTP
is ``sitl.links.mavlink.services.ftp``), so every rule can be tested on its own.

Paths are relative to the root; a leading ``/`` (and PX4's ``/fs/microsd/``) names the root,
so ``/log`` is ``<root>/log``.  A path that leaves the root — ``..`` above it, or a symbolic
link pointing out of it — is refused (``Problem.PROTECTED``), whatever exists out there.
Every failure is a ``FsError`` naming its ``Problem``; nothing else escapes these functions.
"""

from __future__ import annotations

import errno
import os
import tempfile
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import BinaryIO

PX4_PREFIXES = ("/fs/microsd/", "/fs/microsd")   # where PX4 keeps its files on a board
MAX_SESSIONS = 16                                 # open files per link, all clients together


class Problem(Enum):
    """Why a file operation failed (the protocol maps each to its own error code)."""

    FAIL = "failed"
    ERRNO = "system error"
    INVALID_SESSION = "no such session"
    NO_SESSIONS = "all sessions in use"
    EOF = "end of file"
    EXISTS = "already exists"
    PROTECTED = "outside the file root"
    NOT_FOUND = "not found"
    NO_SPACE = "size limit"


class FsError(Exception):
    """A refused file operation: its problem, an errno where the system gave one, a reason."""

    def __init__(self, problem: Problem, why: str = "", err: int = 0) -> None:
        super().__init__(why or problem.value)
        self.problem = problem
        self.errno = err


def _from_os(exc: OSError) -> FsError:
    """An OSError as the problem a client can act on (missing, existing, or errno)."""
    if exc.errno == errno.ENOENT:
        return FsError(Problem.NOT_FOUND, "not found")
    if exc.errno == errno.EEXIST:
        return FsError(Problem.EXISTS, "already exists")
    return FsError(Problem.ERRNO, os.strerror(exc.errno or errno.EIO), exc.errno or errno.EIO)


@dataclass(frozen=True)
class FileLimits:
    """What uploads may take: bytes per file, and bytes written through one session."""

    max_file_bytes: int = 64 * 1024 * 1024
    max_session_bytes: int = 256 * 1024 * 1024


class Sandbox:
    """The root all paths resolve in; made on first use when it is a temporary directory."""

    def __init__(self, root: Path | None = None, limits: FileLimits = FileLimits()) -> None:
        self._root = root
        self._tmp: tempfile.TemporaryDirectory | None = None
        self.limits = limits

    @property
    def root(self) -> Path:
        """The real (symlink-free) root directory, created if it does not exist yet."""
        if self._root is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="sitl-files-")
            self._root = Path(self._tmp.name)
        self._root.mkdir(parents=True, exist_ok=True)
        return Path(os.path.realpath(self._root))

    def resolve(self, text: str) -> Path:
        """The path a client names, inside the root; FsError(PROTECTED) if it leaves it."""
        if "\0" in text:
            raise FsError(Problem.FAIL, "a NUL in the path")
        for prefix in PX4_PREFIXES:
            if text == prefix or text.startswith(prefix + ("" if prefix.endswith("/") else "/")):
                text = text[len(prefix):]
                break
        root = self.root
        parts: list[str] = []
        for part in text.replace("\\", "/").split("/"):
            if part in ("", "."):
                continue
            if part == "..":
                if not parts:
                    raise FsError(Problem.PROTECTED, "path leaves the file root")
                parts.pop()
            else:
                parts.append(part)
        path = root.joinpath(*parts)
        real = Path(os.path.realpath(path))
        if real != root and root not in real.parents:
            raise FsError(Problem.PROTECTED, "path leaves the file root (a link)")
        return path

    def check_size(self, size: int) -> None:
        """Refuse a file that would grow beyond the limit (NO_SPACE, with the reason)."""
        if size > self.limits.max_file_bytes:
            raise FsError(Problem.NO_SPACE, f"file > {self.limits.max_file_bytes} bytes")

    def not_root(self, path: Path) -> None:
        """Refuse an operation on the root itself (removing or renaming it)."""
        if Path(os.path.realpath(path)) == self.root:
            raise FsError(Problem.PROTECTED, "the file root itself")


@dataclass
class Session:
    """One open file of one client."""

    file: BinaryIO
    size: int                   # at open (reads end there, as PX4's)
    writable: bool
    written: int = 0            # bytes written through this session
    burst_offset: int | None = None   # a burst read in progress: the next offset
    burst_seq: int = 0
    burst_sent: int = 0


@dataclass
class Sessions:
    """The open files of one link, keyed by (client, session id); at most MAX_SESSIONS."""

    sandbox: Sandbox
    open: dict[tuple[object, int], Session] = field(default_factory=dict)

    def start(self, client: object, path: Path, mode: str) -> tuple[int, Session]:
        """Open path: "r" to read, "x" to create (must not exist), "w" to write (created if
        missing, kept otherwise); the session id (lowest free of the client) and session."""
        if len(self.open) >= MAX_SESSIONS:
            raise FsError(Problem.NO_SESSIONS, f"at most {MAX_SESSIONS} open files")
        ids = {sid for (c, sid) in self.open if c == client}
        sid = next(k for k in range(256) if k not in ids)
        if path.is_dir():
            raise FsError(Problem.ERRNO, "is a directory", errno.EISDIR)
        if mode == "r" and not path.is_file():
            raise FsError(Problem.NOT_FOUND, "not found")
        flags = {"r": os.O_RDONLY, "x": os.O_WRONLY | os.O_CREAT | os.O_EXCL,
                 "w": os.O_WRONLY | os.O_CREAT}[mode]
        try:
            fd = os.open(path, flags | getattr(os, "O_NOFOLLOW", 0), 0o666)
            size = os.fstat(fd).st_size
        except OSError as exc:
            raise _from_os(exc) from None
        session = Session(os.fdopen(fd, "rb" if mode == "r" else "r+b", buffering=0),
                          size, mode != "r")
        self.open[(client, sid)] = session
        return sid, session

    def get(self, client: object, sid: int) -> Session:
        """The client's open session sid, or FsError(INVALID_SESSION)."""
        session = self.open.get((client, sid))
        if session is None:
            raise FsError(Problem.INVALID_SESSION, f"session {sid} is not open")
        return session

    def read(self, session: Session, offset: int, n: int) -> bytes:
        """Up to n bytes at offset; FsError(EOF) at or past the size the file had at open."""
        if offset >= session.size:
            raise FsError(Problem.EOF)
        try:
            return os.pread(session.file.fileno(), n, offset)
        except OSError as exc:
            raise _from_os(exc) from None

    def write(self, session: Session, offset: int, data: bytes) -> int:
        """Write data at offset within the limits; the bytes written."""
        if not session.writable:
            raise FsError(Problem.ERRNO, "opened for reading", errno.EBADF)
        self.sandbox.check_size(offset + len(data))
        if session.written + len(data) > self.sandbox.limits.max_session_bytes:
            raise FsError(Problem.NO_SPACE,
                          f"session > {self.sandbox.limits.max_session_bytes} bytes")
        try:
            n = os.pwrite(session.file.fileno(), data, offset)
        except OSError as exc:
            raise _from_os(exc) from None
        session.written += n
        return n

    def close(self, client: object, sid: int) -> None:
        """End one session (FsError(INVALID_SESSION) if it is not open)."""
        self.get(client, sid).file.close()
        del self.open[(client, sid)]

    def close_all(self, client: object | None = None) -> None:
        """End every session of a client (all clients' when None)."""
        for key in [k for k in self.open if client is None or k[0] == client]:
            self.open.pop(key).file.close()


def list_entries(path: Path) -> list[tuple[str, str, int]]:
    """A directory's entries sorted by name: ("F", name, size), ("D", name, 0), or
    ("S", "", 0) for what is neither a plain file nor a directory (links, hidden folders)."""
    if not path.is_dir():
        raise FsError(Problem.NOT_FOUND, "no such directory")
    try:
        found = sorted(os.scandir(path), key=lambda e: e.name)
    except OSError as exc:
        raise _from_os(exc) from None
    entries = []
    for entry in found:
        try:
            if entry.is_dir(follow_symlinks=False) and not entry.name.startswith("."):
                entries.append(("D", entry.name, 0))
            elif entry.is_file(follow_symlinks=False):
                entries.append(("F", entry.name, entry.stat(follow_symlinks=False).st_size))
            else:
                entries.append(("S", "", 0))
        except OSError:
            entries.append(("S", "", 0))
    return entries


def crc32_px4(path: Path) -> int:
    """A file's CRC-32 as PX4's crc32part computes it: the reflected 0xEDB88320 table,
    started at 0, no final inversion (what MAVSDK's are_files_identical compares)."""
    import zlib

    crc = 0
    try:
        with open(path, "rb") as f:
            while chunk := f.read(65536):
                crc = ~zlib.crc32(chunk, ~crc & 0xFFFFFFFF) & 0xFFFFFFFF
    except OSError as exc:
        raise _from_os(exc) from None
    return crc


def operate(sandbox: Sandbox, op: str, a: str, b: str = "", length: int = 0) -> None:
    """A path operation: "rm" a file, "mkdir", "rmdir" (empty), "truncate" to length bytes,
    "rename" a to b."""
    path = sandbox.resolve(a)
    try:
        if op == "rm":
            if path.is_dir():
                raise FsError(Problem.ERRNO, "is a directory", errno.EISDIR)
            path.unlink()
        elif op == "mkdir":
            path.mkdir()
        elif op == "rmdir":
            sandbox.not_root(path)
            path.rmdir()
        elif op == "truncate":
            sandbox.check_size(length)
            if not path.is_file():
                raise FsError(Problem.NOT_FOUND, "no such file")
            os.truncate(path, length)
        elif op == "rename":
            sandbox.not_root(path)
            if not os.path.lexists(path):
                raise FsError(Problem.NOT_FOUND, "not found")
            path.rename(sandbox.resolve(b))
        else:
            raise FsError(Problem.FAIL, f"unknown operation {op}")
    except OSError as exc:
        raise _from_os(exc) from None
