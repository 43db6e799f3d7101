"""Bad input ends in RecordingError with a one-line message, and exit code 2 from the CLI."""

from __future__ import annotations

import json
import shutil

import pytest
from mcap.writer import Writer as McapWriter

from harness.cli import main
from recordings import RecordingError, open_recording
from recordings.schema import READABLE_VERSIONS, SCHEMA_VERSION, file_descriptor_set, message_class


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _assert_one_line_error(capsys, path, pattern: str) -> None:
    for argv in (["audit", str(path)], ["audit", str(path), "--detection"]):
        rc, out, err = _cli(capsys, *argv)
        assert rc == 2, (argv, out, err)
        lines = err.strip("\n").split("\n")
        assert len(lines) == 1, err
        assert lines[0].startswith("lfd-arena: error: ")
        assert pattern in lines[0], lines[0]
    with pytest.raises(RecordingError, match=pattern) as info:
        open_recording(path)
    assert "\n" not in str(info.value)


def _foreign_mcap(path) -> None:
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start(profile="", library="other-tool/1.0")
        sid = w.register_schema("Pose", "jsonschema", json.dumps({"type": "object"}).encode())
        cid = w.register_channel("/pose", "json", sid)
        for i in range(3):
            w.add_message(cid, log_time=i, data=json.dumps({"x": i}).encode(), publish_time=i)
        w.finish()


def _versioned(path, *, channel_version: str | None, message_version: int) -> None:
    """A file like ours but claiming another schema version."""
    cls = message_class("RoundOutcome")
    msg = cls(schema_version=message_version, match="m", round=0, winner="expert")
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start(profile="", library="lfd-arena/9.9")
        w.add_metadata("lfd_arena.format", {"format_version": "1"})
        sid = w.register_schema(
            "lfd_arena.RoundOutcome", "protobuf", file_descriptor_set("RoundOutcome")
        )
        meta = {} if channel_version is None else {"schema_version": channel_version}
        cid = w.register_channel("/rounds", "protobuf", sid, meta)
        w.add_message(cid, log_time=1, data=msg.SerializeToString(), publish_time=1)
        w.finish()


def test_missing_file(tmp_path, capsys):
    _assert_one_line_error(capsys, tmp_path / "nope.mcap", "no such file")


def test_empty_file(tmp_path, capsys):
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    _assert_one_line_error(capsys, p, "empty file")


def test_not_mcap(tmp_path, capsys):
    p = tmp_path / "notes.mcap"
    p.write_text("hello, this is\nnot an mcap file\n")
    _assert_one_line_error(capsys, p, "not an MCAP file")


def test_directory(tmp_path, capsys):
    _assert_one_line_error(capsys, tmp_path, "is a directory")


def test_mcap_from_another_tool(tmp_path, capsys):
    p = tmp_path / "other.mcap"
    _foreign_mcap(p)
    _assert_one_line_error(capsys, p, "not an lfd-arena recording")
    with pytest.raises(RecordingError, match="/pose"):
        open_recording(p)


_NEWER = SCHEMA_VERSION + 1  # a version no reader of this code knows


def test_unknown_schema_version_in_channel_metadata(tmp_path, capsys):
    p = tmp_path / "newer.mcap"
    _versioned(p, channel_version=str(_NEWER), message_version=_NEWER)
    _assert_one_line_error(capsys, p, "unknown schema version")


def test_unknown_schema_version_in_messages_only(tmp_path, capsys):
    p = tmp_path / "newer-m.mcap"
    _versioned(p, channel_version=None, message_version=_NEWER)
    _assert_one_line_error(capsys, p, f"unknown schema version {_NEWER}")


def test_unknown_format_version(tmp_path, capsys):
    p = tmp_path / "f2.mcap"
    with open(p, "wb") as f:
        w = McapWriter(f)
        w.start()
        w.add_metadata("lfd_arena.format", {"format_version": str(_NEWER)})
        w.finish()
    _assert_one_line_error(capsys, p, "unknown recording format version")


@pytest.mark.parametrize("version", READABLE_VERSIONS)
def test_readable_versions_are_accepted(tmp_path, version):
    p = tmp_path / f"v{version}.mcap"
    _versioned(p, channel_version=str(version), message_version=version)
    with open_recording(p) as rec:
        assert [r.winner for r in rec.rounds()] == ["expert"]


def test_truncated_and_unfinished(sample_run, tmp_path, capsys):
    run = sample_run()
    data = run.path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    _assert_one_line_error(capsys, cut, "lfd-arena recover")
    unfinished = sample_run("unfinished.mcap", finish=False)
    unfinished.writer.flush()
    copy = tmp_path / "copy.mcap"
    shutil.copy(unfinished.path, copy)
    _assert_one_line_error(capsys, copy, "without a footer")
    unfinished.writer.finish()


def test_corrupt_chunk_is_detected(sample_run, tmp_path, capsys):
    run = sample_run()
    data = bytearray(run.path.read_bytes())
    data[len(data) // 3] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    _assert_one_line_error(capsys, bad, "corrupt")


def test_cli_user_errors(sample_run, tmp_path, capsys):
    run = sample_run()
    rc, _, err = _cli(capsys, "audit", str(run.path), "--round", "1")
    assert rc == 2 and "--round, --match and --learner need" in err
    rc, _, err = _cli(capsys, "audit", str(run.path), "--trajectory", "999")
    assert rc == 2 and "no demonstration with trajectory id 999" in err and err.count("\n") == 1
    rc, _, err = _cli(
        capsys, "recover", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "x.mcap")
    )
    assert rc == 2 and "no such file" in err
