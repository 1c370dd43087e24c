"""Datasets: generation into a Zarr store (deterministic, resumable), inspection, speed.

store (GenerateConfig, generate, load_episodes) -> validate (`darkdrawer inspect`) -> bench
(`darkdrawer bench`: generation against mujoco.rollout's own rate).
"""
