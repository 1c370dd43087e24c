"""darkdrawer: find an object in a dark drawer by touch, given its picture."""

from darkdrawer import _gl

_gl.configure()

__version__ = "0.1.0"


def _register_envs() -> None:
    """Register the Gymnasium environments; their module loads only when one is made."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    for name, entry in (("DrawerRetrieval-v0", "DrawerRetrievalEnv"),
                        ("Explore-v0", "ExploreEnv")):
        if f"darkdrawer/{name}" not in gymnasium.registry:
            gymnasium.register(id=f"darkdrawer/{name}", entry_point=f"darkdrawer.envs:{entry}")


_register_envs()


def load_model(checkpoint, **checks):
    """A trained model (eval mode) by a shipped model's name (`darkdrawer models`) or a
    checkpoint path; ``checks`` as darkdrawer.methods.registry.load_model takes them."""
    from darkdrawer.methods.registry import load_model as load

    return load(checkpoint, **checks)
