"""Acoustic features and the lip-sync measure.

* :mod:`talkinghead.audio.features`: MFCCs and log-mel energies in NumPy/SciPy (Davis &
  Mermelstein 1980, with the mel filterbank, DCT and liftering of the HTK Book, Section 5.4), with
  deltas, one row per video frame: the input of speech-driven synthesis (Fan et al., MTAP 2016).
* :mod:`talkinghead.audio.sync`: an audio-visual offset and a SyncNet-style confidence from the
  mouth opening against the audio envelope or MFCCs, without downloaded weights;
  :mod:`talkinghead.audio.lipsync`: that measure per utterance and system of a corpus split;
* :mod:`talkinghead.audio.inputs`: the network input of speech-driven synthesis (labels, audio
  or both), recorded in the model metadata.

NumPy core; the only file reading is of recordings (:func:`talkinghead.video.read_audio`) in
``inputs`` and ``lipsync``.
"""

from talkinghead.audio.features import (AudioFeatureSettings, audio_features, deltas, hz_to_mel,
                                        log_mel_spectrogram, mel_filterbank, mel_to_hz, mfcc)

__all__ = ["AudioFeatureSettings", "audio_features", "deltas", "hz_to_mel", "log_mel_spectrogram",
           "mel_filterbank", "mel_to_hz", "mfcc"]
