"""Tests of nldob.batch.manifest: records read back, lines that are not records skipped."""

from __future__ import annotations

import json
from dataclasses import asdict

from nldob.batch.manifest import MANIFEST, Fingerprint, Manifest, Record


def _record(name, tmp_path):
    log = tmp_path / f"{name}.csv"
    log.write_text(f"t\n{len(name)}\n")
    fingerprint = Fingerprint.of(log)
    return Record(name, {"gain": 300.0}, fingerprint, fingerprint, {"log": str(log), "status": "ok"})


def test_records_come_back_as_written(tmp_path):
    """What add() appends, a new Manifest of the folder reads back equal (the last record of a name wins)."""
    first = Manifest(tmp_path)
    records = [_record(name, tmp_path) for name in ("a", "b", "a")]
    for record in records:
        first.add(record)
    again = Manifest(tmp_path)
    assert again.records == {"a": records[2], "b": records[1]}


def test_a_line_not_utf8_or_not_a_record_is_skipped(tmp_path):
    """A non-UTF-8 byte, a cut line, JSON not a record or nested too deep: each line skipped, the records around kept.

    The manifest is nldob's own cache of what is done: a damaged line costs a rerun of that log, never the batch.
    """
    good = [_record(name, tmp_path) for name in ("a", "b")]
    lines = [
        json.dumps(asdict(good[0])).encode(),
        b'{"name": "caf\xe9", "parameters": {}}',  # Latin-1, not UTF-8
        b"\xff\xfe\x00garbage",
        json.dumps({"name": "c"}).encode(),  # JSON, not a record
        b"[1, 2, 3]",
        b"[" * 100_000,  # nested deeper than json's recursion limit
        json.dumps(asdict(good[1])).encode(),
        json.dumps(asdict(_record("cut", tmp_path)))[:40].encode(),  # cut by an interruption
    ]
    (tmp_path / MANIFEST).write_bytes(b"\n".join(lines))
    assert Manifest(tmp_path).records == {"a": good[0], "b": good[1]}
