"""The study's model, as the paper writes it: Pyomo declarations and the pure-function muscle
and metabolic library they are built from.

Start from `model.defaults` (every constant), then `model.curves`, `model.force`,
`model.activation` and `model.metabolics`; `model.ocp` declares the optimal-control problem.
The ways to solve it live in the package `solving`, which this one never imports.
"""
