"""Spoken cues for the game of catch (4.8: "pre-recorded and synthesized audio clips
are played at various moments during the catching state").

Each cue (game time, text) is synthesised with ``espeak-ng`` (Debian package
``espeak-ng``; optional, not installed by the bootstrap) to a WAV file, the clips
are mixed at their game times into one mono track (:func:`mix_clips`, clipped to
16 bits), and the track is muxed into the game video with imageio-ffmpeg's
ffmpeg binary (:func:`mux_audio`).
"""

from __future__ import annotations

import shutil
import subprocess
import wave
from pathlib import Path

import numpy as np

SAMPLE_RATE = 22050  # espeak-ng's native rate, Hz


class AudioUnavailable(RuntimeError):
    """The speech synthesiser is not installed."""


def require_espeak() -> str:
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise AudioUnavailable("--audio needs espeak-ng (Debian: apt-get install espeak-ng); it is not installed")
    return exe


def read_wav(path) -> tuple[np.ndarray, int]:
    """Mono float samples in [-1, 1] and the rate (16-bit PCM; several channels are averaged)."""
    with wave.open(str(path), "rb") as w:
        if w.getsampwidth() != 2:
            raise ValueError(f"{path}: only 16-bit PCM is read")
        n, ch, rate = w.getnframes(), w.getnchannels(), w.getframerate()
        x = np.frombuffer(w.readframes(n), dtype="<i2").astype(float) / 32768.0
    return x.reshape(-1, ch).mean(axis=1), rate


def write_wav(path, samples, rate: int = SAMPLE_RATE) -> None:
    x = np.clip(np.asarray(samples, float), -1.0, 1.0)
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(rate))
        w.writeframes((x * 32767.0).round().astype("<i2").tobytes())


def _resample(x: np.ndarray, rate: int, to: int) -> np.ndarray:
    if rate == to or len(x) == 0:
        return x
    n = int(round(len(x) * to / rate))
    return np.interp(np.arange(n) * rate / to, np.arange(len(x)), x)


def mix_clips(clips, duration: float, rate: int = SAMPLE_RATE) -> np.ndarray:
    """One track of ``duration`` s: each (t_start s, samples, clip rate) added at its
    time (resampled to ``rate``), the sum clipped to [-1, 1]; clips past the end are cut."""
    if not (duration >= 0):
        raise ValueError("duration must be >= 0")
    track = np.zeros(int(round(duration * rate)))
    for t, x, r in clips:
        y = _resample(np.asarray(x, float), int(r), rate)
        i = int(round(float(t) * rate))
        if i >= len(track) or i < 0:
            continue
        j = min(len(track), i + len(y))
        track[i:j] += y[: j - i]
    return np.clip(track, -1.0, 1.0)


def synthesise(text: str, path, exe: str | None = None) -> Path:
    exe = exe or require_espeak()
    subprocess.run([exe, "-w", str(path), text], check=True, capture_output=True)
    return Path(path)


def mux_audio(video, audio, out) -> Path:
    """The video's frames with the WAV as its sound track (AAC), written to ``out``."""
    import imageio_ffmpeg

    ff = imageio_ffmpeg.get_ffmpeg_exe()
    subprocess.run([ff, "-y", "-loglevel", "error", "-i", str(video), "-i", str(audio), "-map", "0:v:0",
                    "-map", "1:a:0", "-c:v", "copy", "-c:a", "aac", str(out)], check=True, capture_output=True)
    return Path(out)


def render_cues(cues, out_dir, duration: float, video=None) -> dict:
    """Synthesise the cues, mix them into ``game_audio.wav`` and, with a video, mux
    ``game_with_audio.mp4``. Returns what was written."""
    out = Path(out_dir)
    clip_dir = out / "cues"
    clip_dir.mkdir(parents=True, exist_ok=True)
    exe = require_espeak()
    made, clips = {}, []
    for t, text in cues:
        if text not in made:
            made[text] = read_wav(synthesise(text, clip_dir / f"cue{len(made):02d}.wav", exe))
        x, r = made[text]
        clips.append((t, x, r))
    track = mix_clips(clips, duration)
    write_wav(out / "game_audio.wav", track)
    info = {"track": "game_audio.wav", "cues": len(clips), "clips": len(made)}
    if video is not None and Path(video).exists():
        mux_audio(video, out / "game_audio.wav", out / "game_with_audio.mp4")
        info["video"] = "game_with_audio.mp4"
    return info
