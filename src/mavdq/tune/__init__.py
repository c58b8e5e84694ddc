"""``mavdq tune``: design a config's gains (K_i, f_i, extended's f_o, cascade's) the way
docs/gain-design.md did by hand, and write them into a copy of the config.

:mod:`mavdq.tune.design` holds the design as pure functions on a
:class:`~mavdq.model.ChannelModel`; :mod:`mavdq.tune.write` puts the numbers into the YAML.
"""
