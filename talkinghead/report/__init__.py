"""The report of a run: one HTML page to look at (``talkinghead report``, and ``talkinghead demo``).

``report.html`` shows, for a training run on a corpus:

* the metrics of Table 3 (Eqs. 16–19, :mod:`talkinghead.evaluate`) of the network and the
  frame-wise baselines on the test split, with the paper's rows beside them (its numbers on its
  data: FBB-128 1.122 / 6.286 / 156.502 / 0.647, HMM 1.223 / 6.602 / 167.540 / 0.582);
* the training and validation curves (``train/history.json``);
* predicted against true trajectories of the first appearance dimensions and of the inner-lip
  opening for a test utterance;
* a strip of key frames: recorded | AAM resynthesis | network | baseline;
* links to the videos beside it (``demo.mp4``, ``tts.mp4``).

The pictures are inlined as base64 PNG, the videos are files beside the page, and the page needs
no network.  Plots are drawn by matplotlib when installed (the ``plots`` extra) and by OpenCV
otherwise (:mod:`talkinghead.report.plots`).

=========================  ==================================================================
:mod:`.plots`              line plots as data, drawn by matplotlib or OpenCV
:mod:`.content`            curves, trajectories, lip opening, key frames from arrays
:mod:`.page`               the HTML page (escaped text, inlined images, relative links)
:mod:`.build`              load a run, compute, write the page (:func:`write_report`)
:mod:`.cli`                ``talkinghead report RUN [--corpus C] [-o report.html]``
=========================  ==================================================================
"""

from talkinghead.report.build import make_page, write_report

__all__ = ["make_page", "write_report"]
