"""Jump timing from a camera soundtrack (pure numpy/scipy): WAV input, onsets, jumps, alignment."""
from .config import AudioConfig
from .jumps import AudioAnalysis, AudioJump, analyze_samples
from .onsets import Onset, detect_onsets
from .wav import Audio, AudioFormatError, read_wav


def analyze_wav(path, cfg: AudioConfig = AudioConfig(), g: float = 9.81) -> tuple[Audio, AudioAnalysis]:
    """Read a WAV file and time its jumps (channels averaged)."""
    audio = read_wav(path)
    return audio, analyze_samples(audio.mono(), audio.rate, cfg, g)


__all__ = ['Audio', 'AudioAnalysis', 'AudioConfig', 'AudioFormatError', 'AudioJump', 'Onset',
           'analyze_samples', 'analyze_wav', 'detect_onsets', 'read_wav']
