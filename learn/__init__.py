"""learn: reinforcement learning of the connection F(s) of Braitenberg vehicle 3a.

Depends on :mod:`bvtheory`, never the other way round.
"""
