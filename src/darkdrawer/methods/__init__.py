"""Learning: the protocol, the methods, their tables and reports.

protocol (splits, leakage guards, the novel pool) -> checkpoint (safetensors + config.json)
-> training (the fit loop) -> tables (Table 3's k-NN, baselines) -> paper_networks, paper (the
paper's f1/f2 and Table 2) and encoders, embedding (the methods beyond the paper) -> base (the
Method and Model interface) -> registry (the one list of methods; load_model) -> select
(settings chosen on validation objects) -> run (one run of a method) -> report, compare.
"""
