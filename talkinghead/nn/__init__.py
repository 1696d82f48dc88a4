"""talkinghead.nn — the deep BLSTM regression network of the paper (Section 4), NumPy only.

Modules::

    reference   the readable LSTM / BLSTM / dense / SSE, one equation a line: what every fast path computes
    functional  the public functional API: activations, validators, padding, dense, LSTM / BLSTM with BPTT
                (the kernels are private modules beside it: _lstm_train, _lstm_infer, _workspace)
    layers      Dense (F), LSTM (L), BLSTM (B), Linear output: named parameter views around functional
    network     :class:`Network` ("FBB", ...): flat parameter vector, predict, loss_and_grad
    loss        SSE of Eq. 10 and the output error signal (Eqs. 12-15)
    gradcheck   central-difference gradient checks with a readable report
    interop     exact export to / import from torch.nn (torch optional)
    optim, train, modelio, bench   optimisers, Trainer, model files, benchmark (built on Network)

See ``docs/nn.md`` for every equation, linked to its line of ``reference.py``.  Importing this
package loads numpy and the standard library only.
"""

from talkinghead.nn.functional import pad_batch, unpad
from talkinghead.nn.layers import BLSTM, LSTM, Dense, Linear
from talkinghead.nn.loss import sse, sse_and_grad, sse_grad
from talkinghead.nn.network import Network

__all__ = ["Network", "Dense", "Linear", "LSTM", "BLSTM", "pad_batch", "unpad", "sse", "sse_grad", "sse_and_grad"]
