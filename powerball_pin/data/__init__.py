"""The bundled data files: the model files of the arms the package ships, found from anywhere.

The model files live inside the installed package (``powerball_pin/data/*.yaml``, package data),
so they are found through :mod:`importlib.resources`, whatever the working directory::

    from powerball_pin import load_model
    from powerball_pin.data import bundled_models, model_path

    ur5 = load_model("ur5")              # a bundled name (load_model also takes a file path)
    print(sorted(bundled_models()))      # abb_irb120, kuka_kr6, powerball_lwa4p, ur10, ur5
    path = model_path("ur5")             # the file itself, e.g. to copy and edit it

The names are the file names without ``.yaml`` and without the ``_standard_dh`` / ``_type``
suffix. ``powerball_lwa4p`` is the embedded default model (``load_model()``).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

BUNDLED_MODELS: dict[str, str] = {
    "powerball_lwa4p": "powerball_lwa4p.yaml",
    "ur5": "ur5_standard_dh.yaml",
    "ur10": "ur10_standard_dh.yaml",
    "abb_irb120": "abb_irb120_type.yaml",
    "kuka_kr6": "kuka_kr6_type.yaml",
}
"""Bundled model name -> file name in this package."""


def bundled_models() -> dict[str, Path]:
    """Every bundled model file by name.

    Returns:
        Name (e.g. ``"ur5"``) -> the absolute path of its model file inside the installed
        package (a regular file for a normal or editable install).
    """
    root = resources.files(__name__)
    return {name: Path(str(root.joinpath(file_name))) for name, file_name in BUNDLED_MODELS.items()}


def model_path(name: str) -> Path:
    """The model file of one bundled arm.

    Args:
        name: a bundled name, one of :data:`BUNDLED_MODELS` (e.g. ``"ur5"``).

    Returns:
        The absolute path of its model file.

    Raises:
        LookupError: the name is not bundled (the message lists the bundled names).
    """
    models = bundled_models()
    if name not in models:
        raise LookupError(f"{name!r} is not a bundled model; bundled: {', '.join(sorted(models))}")
    return models[name]
