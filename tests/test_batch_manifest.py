"""The batch manifest is checked before any work: every bad line named by file and line,
exit 2, nothing created. Also the item hash and the warm worker stages."""

from __future__ import annotations

import fcntl
import json
import subprocess
import sys
from pathlib import Path

import pytest
from ci import missing
from conftest import TESTS

from mimika.pipeline.errors import ConfigError
from mimika.pipeline.plugins import load_registry
from mimika.pipeline.profile import load_profile
from mimika.plugins.batch.manifest import read_manifest
from mimika.plugins.batch.plan import plan_tasks
from mimika.plugins.batch.work import WARM, run_item


def jsonl(tmp_path: Path, *rows: object, name: str = "m.jsonl") -> Path:
    path = tmp_path / name
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n" for r in rows))
    return path


def error_of(path: Path) -> str:
    with pytest.raises(ConfigError) as caught:
        read_manifest(path)
    return str(caught.value)


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ({"id": "a", "txt": "hi"}, "txt: unknown key (did you mean 'text'?)"),
        ({"text": "hi"}, "id: required key is missing"),
        ({"id": "../x", "text": "hi"}, "id: '../x' cannot name a file"),
        ({"id": ".hidden", "text": "hi"}, "cannot name a file"),
        ({"id": 7, "text": "hi"}, "id: 7 cannot name a file"),
        ({"id": "a"}, "nothing to render"),
        (
            {"id": "a", "text": "hi", "text_file": "x.txt"},
            "give one of text, text_file, transcript, not text and text_file",
        ),
        ({"id": "a", "audio": ""}, "audio: must be a non-empty string"),
        ({"id": "a", "text": ""}, "text: must be a non-empty string"),
        ({"id": "a", "text": "hi", "set": ["renderer"]}, "set: 'renderer': expected section.key=value"),
        ({"id": "a", "text": "hi", "set": 3}, "set: expected a list"),
        ({"id": "a", "text": "hi", "export": ["json", "JSON"]}, "export: the same extension twice"),
        ({"id": "a", "text": "hi", "export": ["../x"]}, "export: '../x' is not a file extension"),
        ("[1, 2]", "expected a JSON object, got list"),
        ('{"id": "a", "text": "hi"', "not JSON"),
    ],
)
def test_a_bad_line_is_named_with_its_file_and_line(tmp_path, row, message):
    path = jsonl(tmp_path, {"id": "ok", "text": "Fine."}, "", row)
    text = error_of(path)
    assert text.startswith(f"{path}:3: ") and message in text


def test_every_bad_line_is_counted_and_a_duplicate_id_names_the_first(tmp_path):
    rows = [{"id": f"i{n}", "text": "x"} for n in range(20)]
    rows[3] = {"id": "i1", "text": "again"}
    for n in (6, 9, 12, 15, 17, 18, 19):
        rows[n] = {"id": f"i{n}", "txet": "x"}
    text = error_of(jsonl(tmp_path, *rows))
    assert text.endswith(
        "m.jsonl:4: id: 'i1' is already the id of line 2 (bad lines too: 7, 10, 13, 16, 18 and 2 more)"
    )


def test_csv_lines_are_counted_across_quoted_newlines(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text('id,text,set,export\na,"one\ntwo",renderer.use=null; renderer.fps=12,json;csv\nb,,,\n')
    assert error_of(path).startswith(f"{path}:4: nothing to render")
    path.write_text(
        'id,text,set,export\na,"one\ntwo",renderer.use=null; renderer.fps=12,json;csv\n\nb,Hi,,\n'
    )
    items = read_manifest(path).items
    assert [(i.id, i.line) for i in items] == [("a", 2), ("b", 5)]
    assert items[0].overrides == ("renderer.use=null", "renderer.fps=12") and items[0].exports == (
        "json",
        "csv",
    )
    path.write_text("id,txt\na,b\n")
    assert error_of(path) == f"{path}:1: column 2: unknown column 'txt' (did you mean 'text'?)"


def test_a_bad_profile_or_set_key_stops_the_batch_before_any_work(tmp_path, mimika):
    good = [{"id": f"i{n}", "text": "Fine."} for n in range(8)]
    path = jsonl(tmp_path, *good, {"id": "late", "text": "x", "set": {"renderer.fsp": 3}})
    run = mimika("batch", str(path), "-o", str(tmp_path / "out"), "--set", "renderer.use=null", cwd=tmp_path)
    assert run.returncode == 2
    assert run.stderr.strip() == (
        f"mimika: error: {path}:9: --set: renderer.fsp: unknown key (did you mean 'fps'?)"
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("row", "overrides", "message"),
    [
        ({"export": "wav"}, [], ":2: export: cannot write 'wav' (known: "),
        ({"profile": "nope"}, [], ":2: unknown profile 'nope'"),
        ({"profile": "no/such.yaml"}, [], ":2: "),
        ({}, ["renderer.use=window"], ":1: renderer 'window' writes no file"),
        (
            {"set": ["synthesizer.voice=en-gb"], "transcript": "t.json"},
            [],
            ":2: --set: synthesizer.voice: unknown key",
        ),
        ({"id": "results", "export": "jsonl"}, [], ":2: id: 'results' would write over results.jsonl"),
    ],
)
def test_a_bad_profile_or_export_names_its_line(tmp_path, row, overrides, message):
    item = {"id": "b", "text": "x", **row}
    if "transcript" in item:
        del item["text"]
    path = jsonl(tmp_path, {"id": "a", "text": "x"}, item)
    with pytest.raises(ConfigError) as caught:
        plan_tasks(read_manifest(path), load_registry(), tmp_path / "out", "default", overrides)
    assert str(caught.value).startswith(str(path)) and message in str(caught.value)


def test_two_items_may_not_write_the_same_file(tmp_path):
    path = jsonl(
        tmp_path, {"id": "a", "text": "x", "export": "b.json"}, {"id": "a.b", "text": "y", "export": "json"}
    )
    with pytest.raises(ConfigError, match=r"m.jsonl:2: output a.b.json is also line 1's output"):
        plan_tasks(read_manifest(path), load_registry(), tmp_path / "out", "default", ["renderer.use=null"])


def test_the_engine_without_ray_is_one_line_naming_the_extra(tmp_path):
    path = jsonl(tmp_path, {"id": "a", "text": "x"})
    code = "import sys; sys.modules['ray'] = None; from mimika.pipeline.cli import main; main()"

    proc = subprocess.run(
        [sys.executable, "-c", code, "batch", str(path), "-o", "out", "--engine", "ray"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert (
        proc.stderr.strip()
        == "mimika: error: --engine ray needs Ray, which is not installed: pip install 'mimika[batch]'"
    )


def test_the_hash_follows_inputs_and_settings_not_the_output_folder(tmp_path):
    (tmp_path / "t.txt").write_text("Hello.")
    path = jsonl(
        tmp_path,
        {"id": "a", "text_file": "t.txt"},
        {"id": "b", "text": "Hello.", "set": ["mapper.coarticulation=linear"]},
    )
    registry = load_registry()

    def hashes(out: str, *overrides: str) -> list[str]:
        return [
            t.input_hash
            for t in plan_tasks(read_manifest(path), registry, tmp_path / out, "default", overrides)
        ]

    first = hashes("one", "renderer.use=null")
    assert hashes("two", "renderer.use=null") == first
    assert hashes("one", "renderer.use=null", "renderer.fps=25") != first
    (tmp_path / "t.txt").write_text("Hello!")
    changed = hashes("one", "renderer.use=null")
    assert changed[0] != first[0] and changed[1] == first[1]


def test_a_warm_worker_draws_the_same_frames_as_a_fresh_one(tmp_path):
    """The worker keeps its synthesizer and head between items; the frames must not depend on
    what it rendered before (the mapper's track and idle life are per item)."""
    path = jsonl(
        tmp_path,
        {"id": "a", "text": "Hello! [joy] Nice to see you."},
        {"id": "b", "transcript": str(TESTS / "data" / "interop" / "hello.json")},
        {"id": "c", "text": "[sadness] A different line, longer than the first one."},
        {"id": "a2", "text": "Hello! [joy] Nice to see you."},
    )
    tasks = plan_tasks(
        read_manifest(path), load_registry(), tmp_path, "default", ["renderer.use=null", "renderer.fps=10"]
    )
    WARM.forget()
    results = [run_item(task) for task in tasks]
    assert [r["status"] for r in results] == ["done"] * 4
    synthesizer = WARM.stages["synthesizer"][2]
    again = run_item(tasks[0])
    assert WARM.stages["synthesizer"][2] is synthesizer  # kept, not rebuilt
    assert results[0]["digest"] == results[3]["digest"] == again["digest"]
    assert len({r["digest"] for r in results[:3]}) == 3


def test_a_second_batch_into_the_same_folder_is_refused(tmp_path, mimika):
    path = jsonl(tmp_path, {"id": "a", "text": "x"})
    (tmp_path / "out").mkdir()
    with open(tmp_path / "out" / ".batch.lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running batch holds it
        run = mimika("batch", str(path), "-o", str(tmp_path / "out"), cwd=tmp_path)
    assert run.returncode == 2
    assert (
        run.stderr.strip() == f"mimika: error: -o {tmp_path / 'out'}: another mimika batch is writing there"
    )
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_a_recording_is_aligned_with_its_text_or_recognized(tmp_path):
    """`audio` without a transcript goes through the align plugin's `recording` synthesizer."""
    registry = load_registry()
    if "recording" not in registry.items["synthesizer"]:
        missing("the align plugin (synthesizer 'recording') is not installed")
    from mimika.pipeline.audio import write_wav
    from mimika.pipeline.runner import synthesize_all
    from mimika.pipeline.stages import BuildContext
    from mimika.pipeline.text import parse_marked_text

    spec = load_profile("default", registry).stages["synthesizer"]
    voice = spec.factory(spec.config, BuildContext(registry=registry))
    chunks, _ = synthesize_all(voice, parse_marked_text("Good morning, how are you?"))
    voice.close()
    write_wav(tmp_path / "said.wav", chunks, chunks[0].sample_rate)
    seconds = sum(len(c.samples) for c in chunks) / chunks[0].sample_rate
    path = jsonl(
        tmp_path,
        {"id": "aligned", "audio": "said.wav", "text": "Good morning, [joy] how are you?"},
        {"id": "recognized", "audio": "said.wav"},
        {"id": "missing", "audio": "gone.wav"},
    )
    tasks = plan_tasks(
        read_manifest(path), registry, tmp_path, "default", ["renderer.use=null", "renderer.fps=10"]
    )
    aligned, recognized, absent = (run_item(task) for task in tasks)
    assert aligned["status"] == recognized["status"] == "done", (aligned, recognized)
    assert aligned["seconds"] == recognized["seconds"] == pytest.approx(seconds, abs=0.01)
    assert aligned["digest"] != recognized["digest"]  # the text (and its [joy]) changed the face
    assert absent["status"] == "failed" and "gone.wav" in absent["error"]
