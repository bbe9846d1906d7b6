"""Audio cues: synthesised tones, when each cue is due, what is logged, the mixer."""
import numpy as np
import pytest

from game.audio import (CUE_NOTES, PEAK, AudioFeedback, CueKind, CueScheduler, MixerPlayer, SilentPlayer,
                        synthesise)
from game.settings import PatientSettings, SettingsError, dumps, validate, with_value


def test_a_synthesised_note_has_its_frequency_length_and_loudness():
    rate = 22050
    x = synthesise(((880.0, 0.2, 0.5),), rate)
    assert x.dtype == np.int16 and len(x) == round(0.2 * rate)
    spectrum = np.abs(np.fft.rfft(x.astype(float)))
    assert np.fft.rfftfreq(len(x), 1 / rate)[np.argmax(spectrum)] == pytest.approx(880.0, abs=5.0)
    assert np.abs(x).max() == pytest.approx(PEAK * 0.5 * 32767, rel=0.01)
    assert abs(int(x[0])) < 200 and abs(int(x[-1])) < 200  # faded in and out: no click


def test_each_cue_is_its_own_sound():
    rate = 22050
    sounds = {k: synthesise(n, rate) for k, n in CUE_NOTES.items()}
    assert len({(len(s), int(np.abs(s).sum())) for s in sounds.values()}) == len(CueKind)
    # the proper cycle's cue rises, the compensatory one falls
    assert [f for f, _, _ in CUE_NOTES[CueKind.PROPER]] == sorted(f for f, _, _ in CUE_NOTES[CueKind.PROPER])
    falling = [f for f, _, _ in CUE_NOTES[CueKind.COMPENSATORY]]
    assert falling == sorted(falling, reverse=True)


def test_scheduler_leave_once_then_warning_repeating_until_back_inside():
    s = CueScheduler(repeat_s=2.0)
    seq = [(0.0, True, False), (0.1, False, False), (0.2, False, False), (1.0, False, True), (1.5, False, True),
           (3.0, False, True), (4.9, False, True), (5.0, False, True), (5.5, True, False), (6.0, False, False)]
    cues = [(t, k) for t, inside, warn in seq for k in s.update(t, inside, warn)]
    assert cues == [(0.1, CueKind.LEAVE), (1.0, CueKind.WARNING), (3.0, CueKind.WARNING), (5.0, CueKind.WARNING),
                    (6.0, CueKind.LEAVE)]


class Recorder:
    def __init__(self):
        self.played = []

    def play(self, kind, volume):
        self.played.append((kind, volume))
        return True


def test_feedback_logs_every_cue_and_mute_silences_without_losing_the_log():
    rec = Recorder()
    fb = AudioFeedback(rec, volume=0.3)
    fb.update(1.0, False, False)
    fb.verdict(2.5, "proper")
    fb.verdict(3.5, "compensatory")
    assert rec.played == [(CueKind.LEAVE, 0.3), (CueKind.PROPER, 0.3), (CueKind.COMPENSATORY, 0.3)]
    assert fb.log == [{"t": 1.0, "kind": "leave", "audible": True}, {"t": 2.5, "kind": "proper", "audible": True},
                      {"t": 3.5, "kind": "compensatory", "audible": True}]
    muted = AudioFeedback(rec, volume=0.3, muted=True)
    muted.verdict(1.0, "unjudged")
    assert muted.log == [{"t": 1.0, "kind": "unjudged", "audible": False}] and len(rec.played) == 3
    silent = AudioFeedback(SilentPlayer("no device"))
    silent.verdict(1.0, "proper")
    assert silent.log[0]["audible"] is False
    with pytest.raises(ValueError):
        fb.verdict(4.0, "maybe")


def test_mixer_player_plays_under_the_dummy_driver():
    import pygame

    player = MixerPlayer()
    rate, _, _ = pygame.mixer.get_init()
    for kind, notes in CUE_NOTES.items():
        assert player.sounds[kind].get_length() == pytest.approx(sum(d for _, d, _ in notes), abs=2 / rate + 1e-3)
        assert player.play(kind, 0.5)
    assert player.sounds[CueKind.WARNING].get_volume() == pytest.approx(0.5, abs=0.01)
    pygame.mixer.quit()


def test_audio_and_session_length_settings_are_validated_and_round_trip():
    s = with_value(with_value(PatientSettings(name="Ana"), "audio_muted", True), "session_duration_s", 600.0)
    s = with_value(s, "audio_volume", 0.25)
    import tomllib

    assert validate(tomllib.loads(dumps(s))) == s
    for key, bad in (("audio_volume", 1.5), ("audio_muted", "yes"), ("session_duration_s", 5.0)):
        with pytest.raises(SettingsError, match=key):
            with_value(s, key, bad)
