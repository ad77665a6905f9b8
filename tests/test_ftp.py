"""MAVLink FTP with real clients over loopback: MAVSDK's `ftp` plugin (list, download by
burst and by reads, upload, CRC32 compare, remove, directories, escapes refused), PX4's NAK
codes and a retried request with pymavlink, and ten parallel sessions that never mix data."""

from __future__ import annotations

import asyncio
import errno
import os
import random
from pathlib import Path

import pytest
from mavsdk.asyncio.plugins.ftp import FtpAsync, FtpError, FtpResult
from pymavlink import mavutil

from async_helpers import connect_autopilot
from ftp_client import FtpClient, decode
from live_vehicle import live_vehicle
from sitl.links.mavlink.services import ftp as F

M = mavutil.mavlink
MAX_FILE_MB = 0.25


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """A vehicle whose FTP root holds a flight-log folder and two files."""
    work = tmp_path_factory.mktemp("ftp")
    root = work / "root"
    (root / "log" / "2026-01-01").mkdir(parents=True)
    (root / "log" / "2026-01-01" / "10_00_00.ulg").write_bytes(b"ULog\x01" * 100)
    rng = random.Random(3)
    (root / "big.bin").write_bytes(rng.randbytes(100_000))    # three bursts of 35000 bytes
    (root / "small.txt").write_bytes(b"x" * 1000)
    (work / "secret.txt").write_bytes(b"outside the root")
    with live_vehicle("--ftp-root", str(root), "--ftp-max-file-mb", str(MAX_FILE_MB),
                      speed_factor=5.0) as v:
        yield v, root, work


async def _download(ftp: FtpAsync, remote: str, local: Path, burst: bool) -> None:
    async for result, _progress in ftp.download(remote, str(local), burst):
        if result == FtpResult.SUCCESS:
            return


async def _mavsdk_session(address: str, root: Path, work: Path) -> None:
    mavsdk, system = await connect_autopilot(address)
    ftp = FtpAsync(system)
    listing = await ftp.list_directory("/")
    names = {(e.name, e.entry_type.name, e.size_bytes) for e in listing.entries}
    assert {("log", "DIRECTORY"), ("big.bin", "FILE"), ("small.txt", "FILE")} <= \
        {n[:2] for n in names}, names
    assert ("big.bin", "FILE", 100_000) in names
    assert [e.name for e in (await ftp.list_directory("/log/2026-01-01")).entries] == \
        ["10_00_00.ulg"]

    down = work / "down"
    down.mkdir()
    await _download(ftp, "/big.bin", down, True)
    assert (down / "big.bin").read_bytes() == (root / "big.bin").read_bytes()
    await _download(ftp, "/log/2026-01-01/10_00_00.ulg", down, False)
    assert (down / "10_00_00.ulg").read_bytes() == b"ULog\x01" * 100

    up = work / "up.bin"
    up.write_bytes(random.Random(4).randbytes(5000))
    async for result, _ in ftp.upload(str(up), "/"):
        if result == FtpResult.SUCCESS:
            break
    assert (root / "up.bin").read_bytes() == up.read_bytes()
    assert await ftp.are_files_identical(str(up), "/up.bin")
    other = work / "other.bin"
    other.write_bytes(up.read_bytes()[:-1] + b"!")
    assert not await ftp.are_files_identical(str(other), "/up.bin")
    await ftp.rename("/up.bin", "/log/up2.bin")
    assert (root / "log" / "up2.bin").is_file() and not (root / "up.bin").exists()
    await ftp.remove_file("/log/up2.bin")
    assert not (root / "log" / "up2.bin").exists()

    await ftp.create_directory("/newdir")
    assert (root / "newdir").is_dir()
    await ftp.remove_directory("/newdir")
    assert not (root / "newdir").exists()

    for attempt in (lambda: _download(ftp, "../secret.txt", down, True),
                    lambda: _download(ftp, "/../secret.txt", down, False),
                    lambda: ftp.list_directory("../"),
                    lambda: ftp.remove_file("../secret.txt")):
        with pytest.raises(FtpError) as err:
            await attempt()
        assert err.value.result == FtpResult.FILE_PROTECTED
    with pytest.raises(FtpError) as err:         # absolute: a path inside the root
        await _download(ftp, "/etc/passwd", down, True)
    assert err.value.result == FtpResult.FILE_DOES_NOT_EXIST
    assert (work / "secret.txt").read_bytes() == b"outside the root"
    assert not (down / "secret.txt").exists() or (down / "secret.txt").stat().st_size == 0
    del mavsdk


def test_mavsdk_list_download_upload_compare_remove_and_escapes(served):
    v, root, work = served
    asyncio.run(asyncio.wait_for(_mavsdk_session(v.mavsdk_address, root, work), 90.0))


def test_autopilot_version_announces_ftp(served, mavlink):
    v, _root, _work = served
    c = mavlink(v.pymavlink_address)
    mark = c.mark()
    c.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    ver = c.expect("AUTOPILOT_VERSION", since=mark)
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP


def test_nak_codes_are_px4s(served, mavlink):
    v, root, _work = served
    c = mavlink(v.pymavlink_address)
    ftp = FtpClient(c)
    st0 = c.latest("SYS_STATUS").errors_count1
    assert ftp.request(99).nak == F.ERR_UNKNOWN_COMMAND
    assert ftp.request(F.LIST, b"/\0", size=240).nak == F.ERR_INVALID_DATA_SIZE
    assert ftp.request(F.READ, session=7).nak == F.ERR_INVALID_SESSION
    assert ftp.path(F.OPEN_RO, "/missing").nak == F.ERR_FILE_NOT_FOUND
    assert ftp.path(F.OPEN_RO, "@PARAM/param.pck?withdefaults=1").nak == \
        F.ERR_FILE_NOT_FOUND             # MAVProxy's parameter file: it falls back at once
    assert ftp.path(F.CREATE, "/small.txt").nak == F.ERR_FILE_EXISTS
    assert ftp.path(F.OPEN_RO, "../secret.txt").nak == F.ERR_FILE_PROTECTED
    assert ftp.path(F.LIST, "/", offset=50).nak == F.ERR_EOF
    nak = ftp.path(F.REMOVE_DIR, "/log")
    assert nak.nak == F.ERR_FAIL_ERRNO and nak.data[1] == errno.ENOTEMPTY

    opened = ftp.path(F.OPEN_RO, "/small.txt")
    assert opened.opcode == F.ACK and opened.u32 == 1000
    assert ftp.request(F.READ, session=opened.session, offset=1000).nak == F.ERR_EOF
    assert ftp.request(F.TERMINATE, session=opened.session).opcode == F.ACK

    created = ftp.path(F.CREATE, "/toobig.bin")
    assert created.opcode == F.ACK
    limit = int(MAX_FILE_MB * 1024 * 1024)
    mark = c.mark()
    nak = ftp.request(F.WRITE, b"z" * 10, session=created.session, offset=limit - 5)
    assert nak.nak == F.ERR_FAIL_ERRNO and nak.data[1] == errno.ENOSPC
    assert c.expect_text("FTP upload refused", since=mark).text == \
        f"FTP upload refused: file > {limit} bytes"
    assert ftp.request(F.RESET).opcode == F.ACK
    assert ftp.request(F.READ, session=created.session).nak == F.ERR_INVALID_SESSION

    sessions = [ftp.path(F.OPEN_RO, "/small.txt") for _ in range(17)]
    assert [s.nak for s in sessions[:16]] == [None] * 16
    assert sorted(s.session for s in sessions[:16]) == list(range(16))
    assert sessions[16].nak == F.ERR_NO_SESSIONS
    assert ftp.request(F.RESET).opcode == F.ACK
    # unknown opcode, bad size, the escape, the upload beyond the limit: counted as refused
    c.until(lambda: c.latest("SYS_STATUS").errors_count1 >= st0 + 4, 5.0, "refusals counted")
    (root / "toobig.bin").unlink()


def test_a_retried_request_gets_the_same_answer_and_acts_once(served, mavlink):
    v, root, _work = served
    c = mavlink(v.pymavlink_address)
    ftp = FtpClient(c, seq=500)
    mark = c.mark()
    seq = ftp.send(F.CREATE, b"/retry.bin\0")
    first = ftp.answer(seq, F.CREATE, mark)
    mark = c.mark()
    ftp.send(F.CREATE, b"/retry.bin\0", seq=seq)          # the ACK was "lost": again
    again = ftp.answer(seq, F.CREATE, mark)
    assert first == again and first.opcode == F.ACK        # not kErrFailFileExists
    mark = c.mark()
    seq = ftp.send(F.WRITE, b"abc", session=first.session, offset=0)
    w1 = ftp.answer(seq, F.WRITE, mark)
    mark = c.mark()
    ftp.send(F.WRITE, b"abc", session=first.session, offset=0, seq=seq)
    assert ftp.answer(seq, F.WRITE, mark) == w1 and w1.u32 == 3
    assert ftp.request(F.TERMINATE, session=first.session).opcode == F.ACK
    assert (root / "retry.bin").read_bytes() == b"abc"
    # the same request under a new sequence number is a new request
    assert ftp.path(F.CREATE, "/retry.bin").nak == F.ERR_FILE_EXISTS
    assert ftp.path(F.REMOVE_FILE, "/retry.bin").opcode == F.ACK


def test_ten_parallel_sessions_never_mix_data(served, mavlink):
    """Ten clients (components 180..189) each open their own file (each gets session 0)
    and burst-read it, all at once, interleaved on one link."""
    v, root, _work = served
    c = mavlink(v.pymavlink_address)
    files = {180 + k: random.Random(k).randbytes(4000 * (k + 1)) for k in range(10)}
    for comp, data in files.items():
        (root / f"p{comp}.bin").write_bytes(data)
    ftp = FtpClient(c, seq=1000)
    sessions = {}
    for comp in files:
        c.mav.srcComponent = comp
        sessions[comp] = ftp.path(F.OPEN_RO, f"/p{comp}.bin")
    assert {a.session for a in sessions.values()} == {0}
    got = {comp: bytearray() for comp in files}
    mark = c.mark()
    for comp in files:
        c.mav.srcComponent = comp
        ftp.send(F.BURST_READ, session=0, offset=0)

    processed = 0

    def done() -> bool:
        nonlocal processed
        answers = c.messages("FILE_TRANSFER_PROTOCOL", since=mark)
        for m in answers[processed:]:
            a, comp = decode(m), m.target_component
            if a.opcode == F.ACK and a.req_opcode == F.BURST_READ and comp in got and \
                    a.offset == len(got[comp]):
                got[comp] += a.data
                if a.burst_complete and len(got[comp]) < len(files[comp]):
                    c.mav.srcComponent = comp
                    ftp.send(F.BURST_READ, session=0, offset=len(got[comp]))
        processed = len(answers)
        return all(len(got[k]) >= len(files[k]) for k in files)

    c.until(done, 30.0, "ten burst reads")
    for comp in files:
        assert bytes(got[comp]) == files[comp], comp
        c.mav.srcComponent = comp
        assert ftp.request(F.TERMINATE, session=0).opcode == F.ACK
    c.mav.srcComponent = 190
    for comp in files:
        os.unlink(root / f"p{comp}.bin")


def test_root_defaults_to_the_log_directory_else_a_temporary_one(tmp_path, mavlink):
    """With --log DIR the flight-log folder is /log at the FTP root (as PX4 shows
    /fs/microsd/log); without, the root is an empty temporary directory."""
    day_dir = tmp_path / "vehicle1" / "log" / "2026-01-01"   # where vehicle 1's ULogs go
    day_dir.mkdir(parents=True)
    (day_dir / "12_00_00.ulg").write_bytes(b"ULog")
    with live_vehicle(log_dir=tmp_path, speed_factor=5.0) as v:
        ftp = FtpClient(mavlink(v.pymavlink_address))
        listing = ftp.path(F.LIST, "/")
        assert listing.data == b"Dlog\0", listing             # the vehicle's folder, not DIR
        day = ftp.path(F.LIST, "/fs/microsd/log/2026-01-01")
        assert day.data == b"F12_00_00.ulg\t4\0"
    with live_vehicle(speed_factor=5.0) as v:
        ftp = FtpClient(mavlink(v.pymavlink_address))
        empty = ftp.path(F.LIST, "/")
        assert empty.opcode == F.ACK and empty.data == b""
        assert ftp.path(F.CREATE_DIR, "/made").opcode == F.ACK
        assert ftp.path(F.LIST, "/").data == b"Dmade\0"
        assert not (tmp_path / "made").exists()
