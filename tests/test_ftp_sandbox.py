"""The file root MAVLink FTP serves, without MAVLink: paths stay inside, sessions, limits,
PX4's CRC-32 and directory listing."""

from __future__ import annotations

import os

import pytest

from sitl.links import sandbox as fs


def _px4_crc32(data: bytes) -> int:
    """PX4's crc32part, table by table, from 0 (an independent reference)."""
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ 0xEDB88320 if c & 1 else c >> 1
        table.append(c)
    crc = 0
    for b in data:
        crc = table[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc


@pytest.fixture
def box(tmp_path):
    root = tmp_path / "root"
    root.mkdir()
    (root / "log").mkdir()
    (root / "a.txt").write_bytes(b"hello")
    (tmp_path / "secret").write_bytes(b"outside")
    return fs.Sandbox(root, fs.FileLimits(max_file_bytes=1000, max_session_bytes=1500))


def test_paths_resolve_inside_the_root_and_escapes_are_refused(box, tmp_path):
    root = box.root
    assert box.resolve("/") == root and box.resolve("") == root
    assert box.resolve("/log") == root / "log" == box.resolve("/fs/microsd/log")
    assert box.resolve("log/../a.txt") == root / "a.txt"
    assert box.resolve("/etc/passwd") == root / "etc" / "passwd"   # absolute: inside the root
    for bad in ("../secret", "/../secret", "log/../../secret", "..", "a\0b"):
        with pytest.raises(fs.FsError) as err:
            box.resolve(bad)
        assert err.value.problem in (fs.Problem.PROTECTED, fs.Problem.FAIL)
    os.symlink(tmp_path / "secret", root / "link")
    os.symlink(tmp_path, root / "dirlink")
    for bad in ("link", "dirlink/secret", "dirlink"):
        with pytest.raises(fs.FsError) as err:
            box.resolve(bad)
        assert err.value.problem is fs.Problem.PROTECTED


def test_sessions_are_per_client_and_bounded(box):
    s = fs.Sessions(box)
    path = box.resolve("a.txt")
    assert s.start("c1", path, "r")[0] == 0 and s.start("c2", path, "r")[0] == 0
    assert s.start("c1", path, "r")[0] == 1
    assert s.read(s.get("c1", 1), 1, 239) == b"ello"
    with pytest.raises(fs.FsError) as err:
        s.read(s.get("c1", 1), 5, 239)
    assert err.value.problem is fs.Problem.EOF
    with pytest.raises(fs.FsError) as err:
        s.get("c2", 1)
    assert err.value.problem is fs.Problem.INVALID_SESSION
    for _ in range(fs.MAX_SESSIONS - 3):
        s.start("c3", path, "r")
    with pytest.raises(fs.FsError) as err:
        s.start("c4", path, "r")
    assert err.value.problem is fs.Problem.NO_SESSIONS
    s.close_all("c3")
    s.close("c1", 0)
    assert set(s.open) == {("c1", 1), ("c2", 0)}


def test_writes_are_limited_per_file_and_per_session(box):
    s = fs.Sessions(box)
    with pytest.raises(fs.FsError) as err:
        s.start("c", box.resolve("a.txt"), "x")
    assert err.value.problem is fs.Problem.EXISTS
    sid, w = s.start("c", box.resolve("new.bin"), "x")
    assert s.write(w, 0, b"x" * 900) == 900
    with pytest.raises(fs.FsError) as err:
        s.write(w, 900, b"y" * 200)              # 1100 > 1000 bytes per file
    assert err.value.problem is fs.Problem.NO_SPACE
    assert s.write(w, 0, b"z" * 600) == 600      # rewriting stays within the file size
    with pytest.raises(fs.FsError) as err:
        s.write(w, 0, b"z" * 100)                # 1600 > 1500 bytes per session
    assert err.value.problem is fs.Problem.NO_SPACE
    _, r = s.start("c", box.resolve("a.txt"), "r")
    with pytest.raises(fs.FsError) as err:
        s.write(r, 0, b"no")
    assert err.value.problem is fs.Problem.ERRNO
    assert (box.root / "new.bin").read_bytes() == b"z" * 600 + b"x" * 300


def test_operations_listing_and_crc(box):
    fs.operate(box, "mkdir", "/d")
    with pytest.raises(fs.FsError) as err:
        fs.operate(box, "mkdir", "/d")
    assert err.value.problem is fs.Problem.EXISTS
    fs.operate(box, "rename", "a.txt", "d/b.txt")
    fs.operate(box, "truncate", "d/b.txt", length=3)
    assert (box.root / "d" / "b.txt").read_bytes() == b"hel"
    with pytest.raises(fs.FsError) as err:
        fs.operate(box, "rmdir", "d")             # not empty
    assert err.value.problem is fs.Problem.ERRNO and err.value.errno != 0
    with pytest.raises(fs.FsError) as err:
        fs.operate(box, "rmdir", "/")
    assert err.value.problem is fs.Problem.PROTECTED
    with pytest.raises(fs.FsError) as err:
        fs.operate(box, "truncate", "d/b.txt", length=2000)
    assert err.value.problem is fs.Problem.NO_SPACE
    (box.root / ".hidden").mkdir()
    assert fs.list_entries(box.root) == [("S", "", 0), ("D", "d", 0), ("D", "log", 0)]
    assert fs.list_entries(box.root / "d") == [("F", "b.txt", 3)]
    data = bytes(range(256)) * 300
    (box.root / "d" / "big").write_bytes(data)
    assert fs.crc32_px4(box.root / "d" / "big") == _px4_crc32(data) != 0
    fs.operate(box, "rm", "d/b.txt")
    with pytest.raises(fs.FsError) as err:
        fs.operate(box, "rm", "d/b.txt")
    assert err.value.problem is fs.Problem.NOT_FOUND


def test_default_root_is_a_temporary_directory_made_on_first_use():
    box = fs.Sandbox()
    root = box.root
    assert root.is_dir() and root.name.startswith("sitl-files-") and box.root == root
