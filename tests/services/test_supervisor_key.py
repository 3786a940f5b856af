"""The supervisor key file: created private with a random key, read back, refused when unusable."""

from __future__ import annotations

import logging
import stat

import pytest

from seiko.services.supervisor_key import SupervisorKeyError, load_or_create, read


def test_a_missing_file_is_created_private_with_a_random_key_then_read_back(tmp_path):
    path = tmp_path / "supervisor.key"
    key = load_or_create(path)
    assert len(key) == 64 and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_or_create(path) == key == read(path)  # never overwritten
    assert load_or_create(tmp_path / "other.key") != key


def test_an_existing_key_is_its_first_line_and_an_unusable_file_is_refused(tmp_path, caplog):
    path = tmp_path / "shared.key"
    path.write_text("  s3cret  \nsecond line\n")
    path.chmod(0o644)
    with caplog.at_level(logging.WARNING):
        assert read(path) == "s3cret"
    assert "accessible to other users" in caplog.text
    for text, fragment in (("", "is empty"), ("\n", "is empty"), ("x" * 257, "longer than 256 bytes")):
        path.write_text(text)
        with pytest.raises(SupervisorKeyError, match=fragment):
            read(path)
    with pytest.raises(SupervisorKeyError, match="cannot read"):
        read(tmp_path / "missing.key")
    with pytest.raises(SupervisorKeyError, match="cannot create"):
        load_or_create(tmp_path / "no" / "such" / "dir.key")
