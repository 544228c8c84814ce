# Uniformly random actions: the floor of every curve.
kind: random
