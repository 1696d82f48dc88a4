"""Section 5 of Fan et al. (2015) as commands: the experiments that put the library's numbers
beside the paper's.

=========================  ==================================================================
:mod:`.sweep`              the topology x nodes x seed grid of Tables 1-2 (``talkinghead sweep``),
                           on any :class:`concurrent.futures.Executor` (process pool or Dask)
:mod:`.compare`            the Table 3 analogue for any number of runs (``talkinghead compare``)
:mod:`.abtest`             the A/B preference test of Section 5.4 / Fig. 4 (``talkinghead abtest``)
:mod:`.results`            the choice of configuration on validation and the results pages
                           built from the runs' files (``talkinghead results select|build``)
:mod:`.provenance`         the command, commit, date and machine recorded with every result
=========================  ==================================================================

Each module registers its own subcommand (see :data:`talkinghead.cli.COMMANDS`).
"""
