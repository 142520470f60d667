"""The ways to solve the problem that `model` declares: the compiled route (the Pyomo model
converted to CasADi, its Ipopt solver built once per structure and saved: `compiled_route`), the
reference route (Pyomo's own Ipopt interface) and the choice between them (`routes`), a solve's
`Result` read from the model's own expressions (`solution`), and the rule every cache keys its
entries by (`provenance`). `model` never imports this package.
"""
