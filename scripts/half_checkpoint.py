"""A checkpoint's copy with its networks' parameters stored as float16 (half the bytes); the
buffers (the normalisation that config.json repeats) stay float32. Loading casts the weights
back to float32, so the copy is any checkpoint to every command; measure its figures on the
copy itself before shipping it (scripts/ship_models.py).

    python scripts/half_checkpoint.py RUN OUT
"""

import argparse
import json
import shutil
from pathlib import Path

from safetensors.torch import load_file, save_file

import darkdrawer
from darkdrawer.jsonio import dumps_json
from darkdrawer.methods.checkpoint import (
    CHECKPOINT_FORMAT,
    CONFIG_FILE,
    DIGEST_FILE,
    F1_FILE,
    F2_FILE,
    file_digests,
)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoint")
    p.add_argument("out", type=Path)
    args = p.parse_args()
    model = darkdrawer.load_model(args.checkpoint)
    source = Path(model.checkpoint["directory"])
    if args.out.exists():
        raise SystemExit(f"{args.out} exists: give a new folder")
    args.out.mkdir(parents=True)
    shutil.copy2(source / CONFIG_FILE, args.out / CONFIG_FILE)
    for name, net in ((F1_FILE, model.f1), (F2_FILE, model.f2)):
        params = {k for k, _ in net.named_parameters()}
        tensors = {k: v.half() if k in params and v.is_floating_point() else v
                   for k, v in load_file(str(source / name)).items()}
        save_file(tensors, str(args.out / name), metadata={"format": CHECKPOINT_FORMAT})
    (args.out / DIGEST_FILE).write_text(dumps_json(file_digests(args.out)) + "\n")
    darkdrawer.load_model(args.out)  # loads, verified
    sizes = {f.name: f.stat().st_size for f in args.out.iterdir()}
    print(json.dumps({"from": str(source), "to": str(args.out), "bytes": sizes}))


if __name__ == "__main__":
    main()
