"""The devices a command may ask for: one name list for torch training and Warp physics."""

DEVICES = ("auto", "cpu", "cuda")  # auto: CUDA when there is one


def check_device(device: str) -> None:
    """Raise ValueError unless ``device`` is one of DEVICES."""
    if device not in DEVICES:
        raise ValueError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
