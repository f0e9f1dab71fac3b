"""Reading tlogs back: ours and foreign ones, and the byte offset of a damaged record."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.adapters.tlog import TlogCorrupt, read_tlog
from tests.replay.foreign_tlog import write_foreign_tlog


@pytest.fixture
def foreign(tmp_path: Path) -> tuple[Path, list[int]]:
    path = tmp_path / "px4.tlog"
    return path, write_foreign_tlog(path, seconds=3.0)


def test_a_foreign_tlog_reads_whole_with_unknown_messages_undecoded(
    foreign: tuple[Path, list[int]],
) -> None:
    path, offsets = foreign
    records = list(read_tlog(path))
    assert [r.offset for r in records] == offsets
    assert sum(r.message is None for r in records) == 1
    kinds = {r.message.get_type() for r in records if r.message is not None}
    assert kinds == {"HEARTBEAT", "GLOBAL_POSITION_INT"}


def _damaged(path: Path, how: str, offsets: list[int]) -> tuple[Path, int]:
    data = bytearray(path.read_bytes())
    victim = offsets[len(offsets) // 3]
    if how == "truncated":
        data = data[: victim + 12]
    elif how == "no-packet":
        data[victim + 8] = 0x42
    else:  # a payload byte of the record flipped: its CRC fails
        data[victim + 8 + 12] ^= 0xFF
    damaged = path.with_name(f"{how}.tlog")
    damaged.write_bytes(bytes(data))
    return damaged, victim


@pytest.mark.parametrize(
    ("how", "reason"),
    [("truncated", "truncated"), ("no-packet", "no MAVLink packet"), ("crc", "CRC")],
    ids=["truncated", "not-a-packet", "bad-crc"],
)
def test_a_damaged_record_is_named_by_its_offset_after_all_before_it(
    foreign: tuple[Path, list[int]], how: str, reason: str
) -> None:
    path, offsets = foreign
    damaged, victim = _damaged(path, how, offsets)
    seen: list[int] = []

    def read_all() -> None:
        seen.extend(record.offset for record in read_tlog(damaged))

    with pytest.raises(TlogCorrupt, match=f"byte offset {victim}: .*{reason}") as caught:
        read_all()
    assert caught.value.offset == victim
    assert seen == [o for o in offsets if o < victim]


def test_a_stamp_with_no_packet_after_it_is_truncated(tmp_path: Path) -> None:
    path = tmp_path / "stub.tlog"
    path.write_bytes(bytes(5))
    with pytest.raises(TlogCorrupt, match="byte offset 0: truncated"):
        list(read_tlog(path))
