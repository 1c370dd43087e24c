"""Datasets: generation into a Zarr store (deterministic, resumable) and its inspection.

store (GenerateConfig, generate, load_episodes) -> validate (`darkdrawer inspect`).
"""
