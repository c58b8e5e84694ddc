"""Campaigns: every mission × controller × scenario × seed, flown in lockstep on the mock.

``mavdq compare`` is the command over it. The parts, in the order a campaign runs:

* :mod:`.plan`: the combinations, as small frozen dataclasses;
* :mod:`.run`: one flight in-process (the ``mavdq fly`` lockstep path, no logs) → a flat
  result row;
* :mod:`.pool`: every flight on the local cores (a process pool) or on a Dask cluster,
  rows in the plan's order whatever finished first;
* :mod:`.files`: the rows as ``campaign.csv`` and ``campaign.json``, and back;
* :mod:`.table`: the rows aggregated over seeds, rendered as tables.

A flight is deterministic: the same combination gives the same row, bit for bit, in any
process and on any worker.
"""
