"""Speech-driven synthesis (Fan et al., MTAP 2016): the network reads acoustic features of the
audio (:mod:`talkinghead.audio.features`) instead of, or beside, the text labels, so a video
can be made from a recording alone, with no text and no aligner.

* :mod:`talkinghead.speech.inputs`: the network input of each kind (``labels``, ``audio``,
  ``both``) for corpus utterances and for a recording, aligned with the video frames;
* :mod:`talkinghead.speech.synth`: :func:`synthesize_from_audio` (a WAV -> a talking-head video).
"""

from talkinghead.speech.inputs import (INPUT_KINDS, audio_inputs, check_input_kind, combine, input_meta,
                                       input_settings, recording_features, utterance_audio_features)

__all__ = ["INPUT_KINDS", "audio_inputs", "check_input_kind", "combine", "input_meta", "input_settings",
           "recording_features", "utterance_audio_features"]
