"""The optional packages of the physics extra, imported when first needed (``pip install "ftik[physics]"``)."""

from __future__ import annotations

from types import ModuleType

from ..exceptions import MissingDependency

#: The pip extra that installs MuJoCo and mink.
EXTRA = "physics"


def require_mujoco(feature: str = "the MuJoCo plant") -> ModuleType:
    """``import mujoco``, or a :class:`ftik.MissingDependency` naming the extra that installs it."""
    try:
        import mujoco
    except ImportError as exc:
        raise MissingDependency(
            f"{feature} needs MuJoCo: pip install \"ftik[{EXTRA}]\" (or pip install mujoco)", feature, EXTRA
        ) from exc
    return mujoco


def mujoco_available() -> bool:
    """Whether ``import mujoco`` works."""
    try:
        require_mujoco()
    except MissingDependency:
        return False
    return True
