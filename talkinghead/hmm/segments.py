"""Phone segments of a label matrix L, the units the phone HMMs are trained and looked up on, and
the names the HMM set is configured with (its contexts, its trainings, the global model).

Shared by the HMMs (:mod:`talkinghead.hmm.model`) and their training
(:mod:`talkinghead.hmm.train`): the estimator calls its trainer, and the trainer needs these
without importing the estimator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from talkinghead.errors import NetworkError

__all__ = ["CONTEXTS", "GLOBAL", "TRAINING", "PhoneSegment", "phone_segments"]

#: ``context``: monophones, triphones backing off below ``min_count``, tree-clustered triphone states.
CONTEXTS = ("mono", "tri", "tree")
#: ``training``: segmental k-means only (HInit), or that followed by Baum–Welch (HRest, then HERest).
TRAINING = ("viterbi", "baum-welch")

#: Name of the global model every unseen phone backs off to.
GLOBAL = "*"
_N_LABEL_STATES = 3


@dataclass(frozen=True)
class PhoneSegment:
    """One phone of an utterance in video frames ``[start, end)``, with its context (phone indices)."""

    start: int
    end: int
    left: int
    current: int
    right: int


def phone_segments(L: np.ndarray, n_phones: int) -> list[PhoneSegment]:
    """The phone segments of a label matrix L ``(T, 3K+3)`` (layout ``[left K | current K |
    right K | state 3]``, :func:`talkinghead.labels.encode`): a new phone starts where the
    (left, current, right) context changes or the 3-way state falls back."""
    L = np.asarray(L)
    K = n_phones
    if L.ndim != 2 or L.shape[1] != 3 * K + _N_LABEL_STATES or len(L) == 0:
        raise NetworkError(f"labels have shape {L.shape}; the HMM needs the default layout "
                           f"(T, {3 * K + _N_LABEL_STATES}) = [left | current | right | state] for {K} phones")
    ctx = np.stack([L[:, :K].argmax(1), L[:, K:2 * K].argmax(1), L[:, 2 * K:3 * K].argmax(1)], axis=1)
    state = L[:, 3 * K:].argmax(1)
    new = np.ones(len(L), dtype=bool)
    new[1:] = np.any(ctx[1:] != ctx[:-1], axis=1) | (state[1:] < state[:-1])
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], len(L))
    return [PhoneSegment(int(a), int(b), *map(int, ctx[a])) for a, b in zip(starts, ends)]
