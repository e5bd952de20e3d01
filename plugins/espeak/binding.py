"""A small ctypes binding of libespeak-ng: what the synthesizers here need, nothing more.

libespeak-ng keeps all its state in globals, so one loaded library is one engine
for the whole process. Everything that touches it runs under the module-wide
`LOCK`; a synthesis holds it from the first to the last callback, so two
utterances never interleave. The library and its data come from the
`espeakng-loader` wheel unless a path to another libespeak-ng is given.
"""

from __future__ import annotations

import _ctypes
import ctypes
import difflib
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass

from mimika.pipeline.api import ConfigError, StageError

LOCK = threading.RLock()
"""Held for every call into any libespeak-ng loaded here (the engine is process-wide)."""

AUDIO_OUTPUT_SYNCHRONOUS = 2
INITIALIZE_PHONEME_EVENTS = 0x0001
CHARS_UTF8 = 1
SSML = 0x10
ENDPAUSE = 0x1000
POS_CHARACTER = 1

EVENT_LIST_TERMINATED = 0
EVENT_WORD = 1
EVENT_SENTENCE = 2
EVENT_MARK = 3
EVENT_END = 5
EVENT_MSG_TERMINATED = 6
EVENT_PHONEME = 7

PARAM_RATE = 1
PARAM_VOLUME = 2
PARAM_PITCH = 3
PARAM_RANGE = 4

BUFFER_MS = 60
"""Length of the PCM buffer each callback receives: espeak's smallest (1,323 samples at 22,050 Hz);
the first one still comes about 3 ms after espeak_Synth starts."""

RawEvent = tuple[int, int, int, int, str]
"""(type, text_position 1-based, length, sample index from the start of the message, name)."""


class _Event(ctypes.Structure):
    _fields_ = (
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", ctypes.c_char * 8),
    )


class _Voice(ctypes.Structure):
    _fields_ = (
        ("name", ctypes.c_char_p),
        ("languages", ctypes.c_void_p),
        ("identifier", ctypes.c_char_p),
        ("gender", ctypes.c_ubyte),
        ("age", ctypes.c_ubyte),
        ("variant", ctypes.c_ubyte),
        ("xx1", ctypes.c_ubyte),
        ("score", ctypes.c_int),
        ("spare", ctypes.c_void_p),
    )


_CALLBACK = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event)
)
_ID_OFFSET = _Event.id.offset

SynthSink = Callable[[bytes, list[RawEvent]], bool]
"""Receives each PCM buffer (int16 bytes) and its events; returns False to stop synthesis."""


@dataclass(frozen=True)
class VoiceInfo:
    name: str
    identifier: str
    languages: tuple[str, ...]
    gender: str


class Espeak:
    """One initialised libespeak-ng. Get it with `engine()`; call methods only under LOCK."""

    def __init__(self, library_path: str, data_path: str | None) -> None:
        self.library_path = library_path
        self.data_path = data_path
        self._sink: SynthSink | None = None
        self._callback = _CALLBACK(self._on_synth)  # kept referenced for the library's lifetime
        self._voices: list[VoiceInfo] | None = None
        self._load()

    def _load(self) -> None:
        try:
            self.lib = ctypes.CDLL(self.library_path)
        except OSError as exc:
            raise ConfigError(
                f"cannot load libespeak-ng from '{self.library_path}': {exc} "
                "(install the espeakng-loader wheel, or the system package libespeak-ng1)"
            ) from None
        self._declare()
        data = self.data_path.encode() if self.data_path else None
        rate = self.lib.espeak_Initialize(
            AUDIO_OUTPUT_SYNCHRONOUS, BUFFER_MS, data, INITIALIZE_PHONEME_EVENTS
        )
        if rate <= 0:
            raise ConfigError(
                f"libespeak-ng '{self.library_path}' found no espeak-ng-data at '{self.data_path}'"
            )
        self.sample_rate = int(rate)
        self.lib.espeak_SetSynthCallback(self._callback)
        self._voice: str | None = None

    def reload(self) -> None:
        """Unload and load the library again, so the next synthesis starts from fresh C state.

        Why: libespeak-ng keeps synthesis state in statics that neither a call nor
        espeak_Terminate resets (the pitch-flutter phase in wavegen.c, and more), so
        the same text comes out a little different each time. A freshly loaded copy
        repeats exactly; it costs about 3 ms. When something else in the process
        holds the same library, dlclose keeps it and the state carries over; a library
        named by soname alone (library: libespeak-ng.so.1) is never reloaded.
        """
        if "/" not in self.library_path:
            return  # a soname dlopen shares with others (pyttsx3): terminating it would break them
        self.lib.espeak_Terminate()
        handle = self.lib._handle
        del self.lib
        _ctypes.dlclose(handle)
        self._load()

    def _declare(self) -> None:
        lib = self.lib
        lib.espeak_Initialize.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int)
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_SetSynthCallback.argtypes = (_CALLBACK,)
        lib.espeak_SetSynthCallback.restype = None
        lib.espeak_SetVoiceByName.argtypes = (ctypes.c_char_p,)
        lib.espeak_SetVoiceByName.restype = ctypes.c_int
        lib.espeak_SetParameter.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_int)
        lib.espeak_SetParameter.restype = ctypes.c_int
        lib.espeak_ListVoices.argtypes = (ctypes.c_void_p,)
        lib.espeak_ListVoices.restype = ctypes.POINTER(ctypes.POINTER(_Voice))
        lib.espeak_Synth.argtypes = (
            ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
            ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p,
        )  # fmt: skip
        lib.espeak_Synth.restype = ctypes.c_int
        lib.espeak_TextToPhonemes.argtypes = (ctypes.POINTER(ctypes.c_void_p), ctypes.c_int, ctypes.c_int)
        lib.espeak_TextToPhonemes.restype = ctypes.c_char_p
        lib.espeak_Terminate.argtypes = ()
        lib.espeak_Terminate.restype = ctypes.c_int
        self.has_phoneme_switch = hasattr(lib, "espeak_ng_SetPhonemeEvents")
        if self.has_phoneme_switch:
            lib.espeak_ng_SetPhonemeEvents.argtypes = (ctypes.c_int, ctypes.c_int)
            lib.espeak_ng_SetPhonemeEvents.restype = ctypes.c_int
        if hasattr(lib, "espeak_ng_SetRandSeed"):
            lib.espeak_ng_SetRandSeed.argtypes = (ctypes.c_long,)
            lib.espeak_ng_SetRandSeed.restype = None

    # voices -------------------------------------------------------------------------------
    def voices(self) -> list[VoiceInfo]:
        if self._voices is None:
            found: list[VoiceInfo] = []
            array = self.lib.espeak_ListVoices(None)
            i = 0
            while array[i]:
                v = array[i].contents
                found.append(
                    VoiceInfo(
                        name=(v.name or b"").decode("utf-8", "replace"),
                        identifier=(v.identifier or b"").decode("utf-8", "replace"),
                        languages=_languages(v.languages),
                        gender={1: "male", 2: "female"}.get(v.gender, ""),
                    )
                )
                i += 1
            self._voices = found
        return self._voices

    def voice_names(self) -> list[str]:
        names: set[str] = set()
        for v in self.voices():
            names.update(v.languages)
            names.add(v.identifier)
        return sorted(n for n in names if n)

    def voice_for_language(self, language: str) -> str | None:
        """The identifier of the voice `mimika voices` lists first for `language` (the one
        whose own language it is, else the first that speaks it), None if none does."""
        wanted = language.lower()
        speaking = [v for v in self.voices() if wanted in (lang.lower() for lang in v.languages)]
        own = [v for v in speaking if v.languages and v.languages[0].lower() == wanted]
        chosen = (own or speaking)[:1]
        return chosen[0].identifier if chosen else None

    def set_voice(self, name: str) -> None:
        """Select `name` (a language like en-us, an identifier, optionally +variant)."""
        if name == self._voice:
            return
        status = self.lib.espeak_SetVoiceByName(name.encode("utf-8"))
        base, plus, variant = name.partition("+")
        if status != 0 and (spoken_by := self.voice_for_language(base)) is not None:
            # "en-gb" is a language, not a voice name; the voice that speaks it is "gmw/en"
            status = self.lib.espeak_SetVoiceByName(f"{spoken_by}{plus}{variant}".encode())
        if status != 0:
            self._voice = None
            known = [n.lower() for n in self.voice_names()]
            close = difflib.get_close_matches(base.lower(), known, n=5, cutoff=0.5)
            hint = f"; close matches: {', '.join(close)}" if close else ""
            raise ConfigError(f"espeak has no voice '{name}'{hint} (`mimika voices` lists them all)")
        self._voice = name

    def set_prosody(self, rate: int, pitch: int, volume: int, pitch_range: int) -> None:
        values = {PARAM_RATE: rate, PARAM_PITCH: pitch, PARAM_VOLUME: volume, PARAM_RANGE: pitch_range}
        for param, value in values.items():
            self.lib.espeak_SetParameter(param, int(value), 0)

    # synthesis ----------------------------------------------------------------------------
    def synth(self, text: str, sink: SynthSink, *, ssml: bool, ipa: bool) -> None:
        """Synthesize `text` in this thread, handing each buffer to `sink` as it is made.

        Call `reload()` and `set_voice()` first for output that repeats exactly.
        """
        if self.has_phoneme_switch:
            self.lib.espeak_ng_SetPhonemeEvents(1, 1 if ipa else 0)
        elif ipa:
            raise ConfigError(f"libespeak-ng '{self.library_path}' is too old for alphabet: ipa (needs 1.51)")
        if hasattr(self.lib, "espeak_ng_SetRandSeed"):
            self.lib.espeak_ng_SetRandSeed(1)
        data = text.encode("utf-8")
        flags = CHARS_UTF8 | ENDPAUSE | (SSML if ssml else 0)
        self._sink = sink
        try:
            status = self.lib.espeak_Synth(data, len(data) + 1, 0, POS_CHARACTER, 0, flags, None, None)
        finally:
            self._sink = None
        if status not in (0,):  # EE_OK; an abort from the sink also returns EE_OK
            raise StageError(f"espeak_Synth failed with status {status}")

    def _on_synth(self, wav: ctypes._Pointer, count: int, events: ctypes._Pointer) -> int:
        sink = self._sink
        if sink is None:
            return 1
        raw: list[RawEvent] = []
        i = 0
        while True:
            event = events[i]
            kind = event.type
            if kind == EVENT_LIST_TERMINATED:
                break
            if kind == EVENT_MARK:
                pointer = ctypes.c_char_p.from_buffer(event, _ID_OFFSET).value
                name = (pointer or b"").decode("utf-8", "replace")
            elif kind == EVENT_PHONEME:
                name = event.id.decode("utf-8", "ignore")
            else:
                name = ""
            raw.append((kind, event.text_position, event.length, event.sample, name))
            i += 1
        pcm = ctypes.string_at(wav, count * 2) if count > 0 and wav else b""
        try:
            return 0 if sink(pcm, raw) else 1
        except BaseException:  # an exception must not unwind through C; stop the synthesis instead
            return 1

    def text_to_phonemes(self, text: str, ipa: bool = False, separator: str = "|") -> list[str]:
        """Phonemes of each clause of `text`: words split by spaces, phonemes by `separator`."""
        buffer = ctypes.create_string_buffer(text.encode("utf-8"))
        pointer = ctypes.c_void_p(ctypes.addressof(buffer))
        mode = (2 if ipa else 0) | (ord(separator) << 8)
        clauses: list[str] = []
        while pointer.value:
            out = self.lib.espeak_TextToPhonemes(ctypes.byref(pointer), CHARS_UTF8, mode)
            clauses.append((out or b"").decode("utf-8", "replace"))
        return clauses


def _languages(pointer: int | None) -> tuple[str, ...]:
    """espeak's list of (priority byte, NUL-terminated name) pairs, ended by a zero byte."""
    if not pointer:
        return ()
    names: list[str] = []
    offset = 0
    while ctypes.string_at(pointer + offset, 1) != b"\0":
        name = ctypes.string_at(pointer + offset + 1)
        names.append(name.decode("utf-8", "replace"))
        offset += 2 + len(name)
    return tuple(names)


_ENGINES: dict[str, Espeak] = {}


def default_paths() -> tuple[str, str]:
    try:
        import espeakng_loader
    except ImportError:
        raise ConfigError(
            "espeak needs libespeak-ng: pip install espeakng-loader "
            "(or set synthesizer.library to a libespeak-ng)"
        ) from None
    return espeakng_loader.get_library_path(), espeakng_loader.get_data_path()


def engine(library: str | None = None, data: str | None = None) -> Espeak:
    """The process-wide engine for `library` (default: the espeakng-loader wheel's), made once."""
    if library is None:
        library, default_data = default_paths()
        data = data or default_data
    else:
        if os.sep in library and not os.path.exists(library):
            raise ConfigError(
                f"synthesizer.library '{library}' does not exist "
                "(install the system package libespeak-ng1, or leave library unset to use espeakng-loader)"
            )
    key = os.path.realpath(library) if os.path.exists(library) else library
    with LOCK:
        found = _ENGINES.get(key)
        if found is None:
            if "/" in library:
                _hold_system_library()
            found = _ENGINES[key] = Espeak(library, data)
        return found


_SYSTEM: list[ctypes.CDLL] = []


def _hold_system_library() -> None:
    """Load the system libespeak-ng (if any) before a private copy, and keep it loaded.

    Why: both carry the soname libespeak-ng.so.1, and dlopen("libespeak-ng.so.1")
    (what pyttsx3's espeak driver calls) returns any loaded library of that soname.
    Were ours loaded first, pyttsx3 would re-initialise our engine under us; loaded
    this way round, each stays its own engine.
    """
    if _SYSTEM:
        return
    for name in ("libespeak-ng.so.1", "libespeak-ng.so"):
        try:
            _SYSTEM.append(ctypes.CDLL(name))
            return
        except OSError:
            continue
