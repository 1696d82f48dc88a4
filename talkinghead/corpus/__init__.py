"""The audio/visual corpus (see ``docs/corpus.md`` and ``docs/formats.md``).

* :mod:`.format` — the on-disk corpus: manifest ``corpus.json``, :class:`Corpus` (open,
  validate, stored train/valid/test split);
* :mod:`.features` — L (labels) and V (AAM appearance) per utterance, streamed and cached;
* :mod:`.ingest` — real recordings + alignments + landmarks -> corpus; cutting long recordings;
* :mod:`.trackers` — optional MediaPipe landmark tracker (468 -> iBUG 68);
* :mod:`.articulation` — coarticulation model of the synthetic speaker (pure functions);
* :mod:`.synthetic` — the photo-real synthetic speaker (face, renderer, trajectories);
* :mod:`.build` — writing utterances and generating the synthetic corpus;
* :mod:`.arctic` — the shipped CMU ARCTIC part-A prompts and slt alignments.
"""

from talkinghead.corpus.build import synthesize_corpus, write_utterance
from talkinghead.corpus.features import FeatureExtractor, LabelSettings, build_aam
from talkinghead.corpus.format import Corpus, Utterance, make_split, open_corpus, write_manifest
from talkinghead.corpus.ingest import cut_recording, ingest
from talkinghead.corpus.synthetic import SpeakerFace, SpeakerRenderer, SyntheticSpeaker
from talkinghead.corpus.trackers import MEDIAPIPE_TO_IBUG68, MediaPipeTracker

__all__ = [
    "Corpus", "FeatureExtractor", "LabelSettings", "MEDIAPIPE_TO_IBUG68", "MediaPipeTracker", "SpeakerFace",
    "SpeakerRenderer", "SyntheticSpeaker", "Utterance", "build_aam", "cut_recording", "ingest", "make_split",
    "open_corpus", "synthesize_corpus", "write_manifest", "write_utterance",
]
