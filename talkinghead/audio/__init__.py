"""Acoustic features and the lip-sync measure.

* :mod:`talkinghead.audio.features`: MFCCs and log-mel energies in NumPy/SciPy (Davis &
  Mermelstein 1980, with the mel filterbank, DCT and liftering of the HTK Book, Section 5.4), with
  deltas, one row per video frame: the input of speech-driven synthesis (Fan et al., MTAP 2016).
* :mod:`talkinghead.audio.sync`: an audio-visual offset and a SyncNet-style confidence from the
  mouth opening against the audio envelope, without downloaded weights.

NumPy core, no file I/O except :func:`talkinghead.audio.features.audio_features_file`.
"""

from talkinghead.audio.features import (AudioFeatureSettings, audio_features, deltas, hz_to_mel,
                                        log_mel_spectrogram, mel_filterbank, mel_to_hz, mfcc)

__all__ = ["AudioFeatureSettings", "audio_features", "deltas", "hz_to_mel", "log_mel_spectrogram",
           "mel_filterbank", "mel_to_hz", "mfcc"]
