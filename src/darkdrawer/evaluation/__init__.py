"""Evaluation: how a trained method is measured, chosen, reported and compared.

Rule: evaluation imports methods (the Method/Model contract, the protocol's splits, training
settings, checkpoints) and methods never import evaluation. A new metric goes here: computed in
tables, run by run.tables, shown by report; a new method goes to darkdrawer.methods.
"""
