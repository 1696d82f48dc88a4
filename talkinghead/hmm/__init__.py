"""The HMM baseline of Section 5.3 (Fan et al. 2015; its reference [9]): five-state phone HMMs
over appearance vectors with dynamic features, ML training within the phone boundaries, trajectory
generation by MLPG and minimum-generation-error refinement.

========================  ====================================================================
:mod:`.features`          Δ / ΔΔ features and the window matrix W; the HMM frame rate
:mod:`.model`             :class:`PhoneHMMs` (synthesis, back-off) and the ``talkinghead.hmm`` file
:mod:`.train`             ML training: HInit (Viterbi), HRest and HERest (Baum–Welch), durations
:mod:`.forward_backward`  forward–backward in log space and Viterbi over padded chains
:mod:`.baum_welch`        E-step statistics over chains of tied states, the floored M-step
:mod:`.tree`              decision trees grown by MDL; :mod:`.questions` the phonetic questions
:mod:`.tree_train`        tree-clustered triphone states (``context="tree"``), the duration tree
:mod:`.mlpg`              parameter generation by banded Cholesky, O(T)
:mod:`.mge`               minimum generation error with the O(T) banded gradient
:mod:`.run`               a baseline run directory beside a network run (``talkinghead baseline train``)
========================  ====================================================================
"""

from talkinghead.hmm.features import delta_features, window_matrix
from talkinghead.hmm.mge import MGE
from talkinghead.hmm.mlpg import mlpg
from talkinghead.hmm.model import HMMWarning, PhoneHMMs, load_hmms

__all__ = ["HMMWarning", "MGE", "PhoneHMMs", "delta_features", "load_hmms", "mlpg", "window_matrix"]
