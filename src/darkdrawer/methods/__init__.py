"""Methods: the Method/Model contract, each method's networks and training, and checkpoints.

Rule: methods never import darkdrawer.evaluation (which measures them). A new built-in method is
a module here whose Method object joins registry.BUILT_IN (its chosen settings go to selected);
an installed package adds one through the ``darkdrawer.methods`` entry point (registry).

protocol (splits, run settings, leakage guards: the terms of the contract) -> networks (shared
blocks), checkpoint -> training (deterministic torch, the fit loop) -> base (Method, Model) ->
paper_networks, paper (the paper's f1, f2 and Table 2) and encoders, embedding_config,
embedding_training, selected, embedding (the methods beyond the paper) -> registry.
"""
