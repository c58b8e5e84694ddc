"""``mavdq identify``: the rate-level channel models of DESIGN §2 from flight data.

:mod:`.fit` holds the pure least-squares fits, :mod:`.data` reads a flight folder
(flight.csv, or the tlog alone) into the time series they need, :mod:`.output` writes
a config with the fitted numbers. Heavy imports (numpy, scipy) stay inside them: the
command line imports this package only when ``identify`` runs.
"""
