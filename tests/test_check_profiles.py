"""`mimika check` validates a profile's `live:` and `responder:` sections as serve does, so a
profile it passes is one serve accepts."""

from __future__ import annotations

import pytest

GOOD = "extends: tone\nlive: {fps: 30, ease: 0.2}\nresponder: {use: echo}\n"

BAD_LIVE = [
    ("live: {fps: -1}\n", "live.fps: input should be greater than or equal to 1"),
    ("live: {fsp: 30}\n", "live.fsp: unknown key (did you mean 'fps'?)"),
    ("live: {fade: 0.5}\n", "live.fade: input should be less than or equal to 0.03"),
]
BAD_RESPONDER = [
    ("responder: {use: nosuch}\n", "responder.use: unknown responder 'nosuch'"),
    ("responder: {use: [echo]}\n", "responder.use: must be a responder name"),
    ("responder: {use: echo, volume: 3}\n", "responder.volume: unknown key"),
    ("responder: {use: rules, path: no-such-rules.yaml}\n", "no-such-rules.yaml"),
    ("responder: {use: command, command: no-such-program-here}\n", "'no-such-program-here' not found"),
]


def last_line(result) -> str:
    assert "Traceback" not in result.stderr, result.stderr
    return result.stderr.strip().splitlines()[-1]


def test_a_good_live_and_responder_section_passes(tmp_path, mimika):
    (tmp_path / "p.yaml").write_text(GOOD)
    result = mimika("check", "p.yaml", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("p.yaml: ok")


@pytest.mark.parametrize(("section", "expected"), BAD_LIVE)
def test_a_bad_live_section_is_one_line_naming_the_file_and_key(tmp_path, mimika, section, expected):
    (tmp_path / "p.yaml").write_text("extends: tone\n" + section)
    result = mimika("check", "p.yaml", cwd=tmp_path)
    assert result.returncode == 2
    line = last_line(result)
    assert line.startswith("mimika: error: p.yaml: live.") and expected in line, line


@pytest.mark.parametrize(("section", "expected"), BAD_RESPONDER)
def test_check_refuses_the_responder_serve_refuses_with_the_same_line(tmp_path, mimika, section, expected):
    (tmp_path / "p.yaml").write_text("extends: tone\n" + section)
    checked = mimika("check", "p.yaml", cwd=tmp_path)
    served = mimika("serve", "-p", "p.yaml", "--port", "0", cwd=tmp_path)
    assert checked.returncode == served.returncode == 2
    assert expected in last_line(checked), last_line(checked)
    assert last_line(checked) == last_line(served)


def test_set_overrides_of_live_are_checked(tmp_path, mimika):
    result = mimika("check", "tone", "--set", "live.ease=-1", cwd=tmp_path)
    assert result.returncode == 2
    assert "live.ease: input should be greater than or equal to 0" in last_line(result)


def test_a_key_with_a_newline_or_escape_is_still_one_line(tmp_path, mimika):
    (tmp_path / "p.yaml").write_text('extends: tone\n"bad\\nsection\\e[31m": {}\n')
    result = mimika("check", "p.yaml", cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert all(line.startswith("mimika: ") for line in lines) and "\x1b" not in result.stderr, lines
    assert lines[-1].startswith("mimika: error: p.yaml: bad\\nsection\\x1b[31m: unknown section")
