"""The limits module: defaults, environment overrides, and the bounded read."""

from __future__ import annotations

import pytest

from mimika.pipeline.errors import ConfigError
from mimika.pipeline.files import read_limited
from mimika.pipeline.limits import Limits, check_media_seconds, limits


def test_defaults_apply_without_the_environment(monkeypatch):
    for name in Limits.__dataclass_fields__:
        monkeypatch.delenv(f"MIMIKA_{name.upper()}", raising=False)
    assert limits() == Limits()
    assert Limits().max_media_seconds == 3600.0
    assert Limits().max_utterance_seconds == 120.0


def test_an_environment_variable_overrides_one_limit(monkeypatch):
    monkeypatch.setenv("MIMIKA_MAX_EVENTS", "12")
    monkeypatch.setenv("MIMIKA_MAX_MEDIA_SECONDS", "7.5")
    assert limits().max_events == 12
    assert limits().max_media_seconds == 7.5
    with pytest.raises(ConfigError, match="MIMIKA_MAX_MEDIA_SECONDS"):
        check_media_seconds(8.0, "x.tsv")
    check_media_seconds(7.0, "x.tsv")


@pytest.mark.parametrize("raw", ["lots", "-1", "0", "inf", "nan", "1.5"])
def test_a_bad_override_is_a_one_line_error(monkeypatch, raw):
    monkeypatch.setenv("MIMIKA_MAX_EVENTS", raw)
    with pytest.raises(ConfigError, match="MIMIKA_MAX_EVENTS"):
        limits()


def test_check_media_seconds_refuses_infinity_and_nan():
    for value in (float("inf"), float("nan")):
        with pytest.raises(ConfigError, match="limit"):
            check_media_seconds(value, "x")


def test_read_limited_stops_at_the_limit_on_an_endless_file():
    with pytest.raises(ConfigError, match="more than 1,000 bytes"):
        read_limited("/dev/zero", 1000, "/dev/zero")


def test_read_limited_reads_a_file_at_the_limit(tmp_path):
    path = tmp_path / "t.txt"
    path.write_bytes(b"a" * 10)
    assert read_limited(path, 10, str(path)) == b"a" * 10
    with pytest.raises(ConfigError, match="file not found"):
        read_limited(tmp_path / "none", 10, "none")
    with pytest.raises(ConfigError, match="folder"):
        read_limited(tmp_path, 10, "dir")
