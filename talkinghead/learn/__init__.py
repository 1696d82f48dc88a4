"""talkinghead.learn — where a student learns BPTT by doing it: graded exercises and a bug hunt.

Modules::

    workspace   the exercise file (talkinghead/data/learn/lstm_exercises.py) without or with its
                solutions, written to a directory and loaded back as a module
    grader      runs a student's functions on fixed inputs against the expected values and
                central differences, and says per tensor what is wrong (CS231n's thresholds)
    mutations   one-line bugs planted in a copy of a module's source (mutation testing)
    hunt        the bug hunt: one hidden bug in a copy of nn/reference.py, a gradient-check
                report, answers by line number, a score; reproducible from a seed
    cli         ``talkinghead learn list | start | check | hunt ...``

Built on :mod:`talkinghead.nn` (the reference and the gradient check) and nothing above it.
"""
