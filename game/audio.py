"""Audio feedback: synthesised cues for the shoulder biofeedback and the cycle verdicts.

When the patient watches the hand rather than the screen, sound is the channel that
reaches them. Five cues (``CueKind``), each a few notes synthesised with numpy (sine
tones with raised-cosine edges, no sound files):

- ``leave``: one short soft blip when the shoulder leaves the tolerance region;
- ``warning``: a low double pulse once the shoulder has been outside longer than allowed
  (the indicator's orange warning, ``game.feedback``), repeated every
  ``AudioParams.warning_repeat_s`` while the warning lasts;
- ``proper``: a rising major triad for a proper cycle (the pleasant one);
- ``compensatory``: a falling minor third for a compensatory cycle;
- ``unjudged``: one neutral mid tone for a cycle the tracker could not see.

``CueScheduler`` decides which cues are due from the feedback state (pure logic);
``AudioFeedback`` plays them through a ``Player`` at the therapist's volume (settings
``audio_volume``, ``audio_muted``) and logs each one as ``{"t": s, "kind": ..., "audible":
bool}`` (t on the session's clock, that of the cycles' ``t_start``; audible False when
muted or without an audio device), which ends up in session.json's ``audio_cues``.
Headless runs use SDL's dummy audio driver: the cues are mixed and logged, nobody hears them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from tracking.compensation import COMPENSATORY, PROPER, UNJUDGED


class CueKind(StrEnum):
    LEAVE = "leave"
    WARNING = "warning"
    PROPER = PROPER
    COMPENSATORY = COMPENSATORY
    UNJUDGED = UNJUDGED


# each cue: notes (frequency Hz, duration s, relative loudness 0..1), played one after the other
CUE_NOTES: dict[CueKind, tuple[tuple[float, float, float], ...]] = {
    CueKind.LEAVE: ((880.0, 0.08, 0.5),),
    CueKind.WARNING: ((330.0, 0.16, 1.0), (0.0, 0.08, 0.0), (330.0, 0.16, 1.0)),
    CueKind.PROPER: ((523.25, 0.11, 0.8), (659.25, 0.11, 0.8), (783.99, 0.22, 0.8)),  # C5 E5 G5
    CueKind.COMPENSATORY: ((392.0, 0.16, 0.9), (329.63, 0.26, 0.9)),  # G4 E4
    CueKind.UNJUDGED: ((440.0, 0.18, 0.6),),
}
EDGE_S = 0.01  # raised-cosine fade in and out of each note, s (no clicks)
PEAK = 0.5  # peak amplitude of a full-loudness note at volume 1, share of int16 full scale


@dataclass(frozen=True)
class AudioParams:
    """sample_rate_hz: mixer rate. warning_repeat_s: s between repeated warning cues."""

    sample_rate_hz: int = 22050
    warning_repeat_s: float = 2.5


def synthesise(notes: tuple[tuple[float, float, float], ...], rate_hz: int) -> np.ndarray:
    """Mono int16 samples of ``notes`` (frequency Hz (0 = rest), duration s, loudness 0..1)
    one after the other, each with raised-cosine edges of ``EDGE_S``; peak ``PEAK`` x
    loudness of full scale."""
    parts = []
    for freq, dur, loud in notes:
        n = int(round(dur * rate_hz))
        t = np.arange(n) / rate_hz
        wave = np.sin(2.0 * math.pi * freq * t) * loud if freq > 0 else np.zeros(n)
        k = min(int(EDGE_S * rate_hz), n // 2)
        if k > 0:
            ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(k) / k)
            wave[:k] *= ramp
            wave[n - k:] *= ramp[::-1]
        parts.append(wave)
    return np.round(np.concatenate(parts) * PEAK * 32767).astype(np.int16)


class Player(Protocol):
    """Plays a cue at a volume 0..1; returns True when it went to an audio device."""

    def play(self, kind: CueKind, volume: float) -> bool: ...


class SilentPlayer:
    """No audio device (the mixer could not start): nothing is played."""

    def __init__(self, reason: str = ""):
        self.reason = reason

    def play(self, kind: CueKind, volume: float) -> bool:
        return False


class MixerPlayer:
    """pygame.mixer with the cues synthesised once (mono or stereo, as the mixer opened)."""

    def __init__(self, params: AudioParams = AudioParams()):
        import pygame

        if not pygame.mixer.get_init():
            pygame.mixer.init(frequency=params.sample_rate_hz, size=-16, channels=1, buffer=512)
        rate, _, channels = pygame.mixer.get_init()
        self.sounds = {}
        for kind, notes in CUE_NOTES.items():
            mono = synthesise(notes, rate)
            samples = np.repeat(mono[:, None], channels, axis=1) if channels > 1 else mono
            self.sounds[kind] = pygame.mixer.Sound(buffer=np.ascontiguousarray(samples).tobytes())

    def play(self, kind: CueKind, volume: float) -> bool:
        sound = self.sounds[kind]
        sound.set_volume(volume)
        sound.play()
        return True


def open_player(params: AudioParams = AudioParams()) -> Player:
    """The mixer player, or a silent one (with the reason) when no audio device opens."""
    try:
        return MixerPlayer(params)
    except Exception as exc:  # pygame.error: no audio device; the game plays on without sound
        return SilentPlayer(f"no sound: {exc}")


@dataclass
class CueScheduler:
    """Which cues are due, from successive (t s, inside, warning) updates of the feedback
    (``game.feedback.ShoulderFeedback``): ``leave`` when the shoulder goes outside (unless
    the warning is already on), ``warning`` when the warning starts and every
    ``repeat_s`` while it lasts."""

    repeat_s: float = AudioParams.warning_repeat_s
    was_inside: bool = True
    warning_cue_t: float | None = None  # time of the last warning cue while the warning lasts

    def update(self, t: float, inside: bool, warning: bool) -> list[CueKind]:
        due = []
        if warning:
            if self.warning_cue_t is None or t - self.warning_cue_t >= self.repeat_s:
                due.append(CueKind.WARNING)
                self.warning_cue_t = t
        else:
            self.warning_cue_t = None
            if self.was_inside and not inside:
                due.append(CueKind.LEAVE)
        self.was_inside = inside
        return due


@dataclass
class AudioFeedback:
    """Plays and logs the cues of one session. volume 0..1; muted: nothing audible (the
    cues are still logged, with audible False). log: the session's ``audio_cues`` list."""

    player: Player
    volume: float = 0.6
    muted: bool = False
    scheduler: CueScheduler = field(default_factory=CueScheduler)
    log: list[dict] = field(default_factory=list)

    def update(self, t: float, inside: bool, warning: bool) -> None:
        """The indicator's state at session time t (s)."""
        for kind in self.scheduler.update(t, inside, warning):
            self.cue(t, kind)

    def verdict(self, t: float, verdict: str) -> None:
        """A cycle's verdict ("proper", "compensatory", "unjudged") at session time t (s)."""
        self.cue(t, CueKind(verdict))

    def cue(self, t: float, kind: CueKind) -> None:
        audible = not self.muted and self.volume > 0 and self.player.play(kind, self.volume)
        self.log.append({"t": round(float(t), 3), "kind": str(kind), "audible": bool(audible)})
