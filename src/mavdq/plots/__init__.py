"""Figures of flights and campaigns, as PNG files (``mavdq report``).

Named ``plots`` rather than ``report``: :mod:`mavdq.service.report` already is the report
(the JSON of DESIGN §5), and this package only draws what a flight or a campaign wrote.
It reads files, never flies: :mod:`.flight` a flight's folder (``flight.csv`` and
``report.json``) in the paper's layout, :mod:`.campaign` a campaign's rows as box plots.
matplotlib is imported only here, with the ``Agg`` backend unless a window was asked for
(:mod:`.canvas`); ``pip install 'mavdq[plot]'``.
"""
