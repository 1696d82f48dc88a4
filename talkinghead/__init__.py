"""talkinghead: photo-real talking heads with deep bidirectional LSTMs.

A pure-NumPy implementation of Fan, Wang, Soong and Xie, "Photo-real talking
head with deep bidirectional LSTM", ICASSP 2015.

Subpackages
-----------
nn      the deep BLSTM regression network with hand-written BPTT (Section 4)
labels  contextual phone labels L (Section 3.1)
aam     lower-face active appearance model V (Section 3.2)
corpus  on-disk audio/visual database and the built-in synthetic speaker
render  warp-based renderer and video/audio I/O
"""

__version__ = "0.1.0"

from talkinghead import errors  # noqa: F401  (re-exported for convenience)
