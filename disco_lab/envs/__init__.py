"""Environments of the paper's policy experiments.

- :mod:`.pusht`   Push-T (gym-pusht 0.1.8, pymunk): the paper's start distribution, the four detour
                  tasks, the env's own success and the *instruction followed* predicate.
- :mod:`.pusht_expert`  a scripted expert (push primitives planned with the env's own physics)
                  for the LEFT / RIGHT detour demonstrations.
"""
