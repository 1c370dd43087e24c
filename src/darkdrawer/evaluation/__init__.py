"""Evaluation: how a trained method is measured, chosen, reported and compared.

Rule: evaluation imports methods (the contract, the protocol's splits, checkpoints) and methods
never import evaluation. A new metric goes here: computed in tables, run by run.tables, shown
by report (and figures); a new method goes to darkdrawer.methods.

tables (Table 3's k-NN, baselines), retrieval (mAP over the novel gallery) -> select (settings
chosen on validation objects) -> published (the paper's numbers) -> figures -> report -> run
(one run of a method) -> compare.
"""
