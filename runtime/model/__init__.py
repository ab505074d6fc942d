"""The actuator's physics: parameters, electrochemical admittance, beam FEM, plants.

Modules: :mod:`.params` (parameter sets, TOML files), :mod:`.admittance` (exact and series
admittance), :mod:`.identification` (fitting the admittance to pole/zero tables or frequency
responses; the interval third-order model of the "Golubev method"), :mod:`.fem` (Euler-Bernoulli
beam with a tip mass), :mod:`.plant` (voltage-to-tip-displacement plant and plant families;
the :class:`~.plant_family.PlantFamily` object in :mod:`.plant_family`),
:mod:`.convergence` (series vs exact admittance, FEM vs analytic beam), :mod:`.validation`
(argument checks). Nothing here knows the paper's printed numbers; those live in
:mod:`trilayer.runtime.paper`.
"""
