"""Scene files: the resolver, ``<default>`` parameters, referenced assets and the content digest.

Scenes are Mitsuba 3 XML files in metres in the display frame (``docs/rendering.md``). A scene
is named either by a bare name (``"glasses"`` → ``scenes/glasses.xml`` of the lfsim checkout,
or of ``$LFSIM_SCENES`` when set) or by a path. Its ``<default name=… value=…/>`` entries are
the parameters a caller may set; anything else is an error. Meshes and textures are referenced
with ``<string name="filename" value="…"/>`` relative to the scene file; the ones that
``scenes/make_assets.py`` knows are generated on first use (atomically), so a fresh checkout
renders without a build step.

This module does not import Mitsuba.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import threading
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "SceneFile",
    "SCENES_DIR",
    "scene_names",
    "resolve_scene",
    "load_scene_file",
    "ensure_assets",
]

#: The scenes folder of this lfsim checkout (``$LFSIM_SCENES`` overrides it).
SCENES_DIR = Path(__file__).resolve().parents[2] / "scenes"

_ASSET_LOCK = threading.Lock()


def _scenes_dir() -> Path:
    env = os.environ.get("LFSIM_SCENES")
    return Path(env) if env else SCENES_DIR


def scene_names() -> list[str]:
    """Names of the scenes in the scenes folder (file stems of ``*.xml``)."""
    d = _scenes_dir()
    return sorted(p.stem for p in d.glob("*.xml")) if d.is_dir() else []


@dataclass(frozen=True)
class SceneFile:
    """A parsed scene file.

    Attributes
    ----------
    path : Path
        Absolute path of the XML file.
    defaults : dict[str, str]
        ``<default>`` parameters and their default values, as written in the file.
    assets : tuple[Path, ...]
        Files the scene references (meshes, textures), absolute, in document order.
    """

    path: Path
    defaults: dict = field(default_factory=dict)
    assets: tuple = ()

    @property
    def name(self) -> str:
        return self.path.stem

    def check_params(self, params: dict | None) -> dict[str, str]:
        """Merge ``params`` over the defaults; every value as the string Mitsuba substitutes.

        Raises
        ------
        ValueError
            For a parameter the file does not declare with ``<default>`` (naming the file and
            the known parameters), or a value that is not a finite number / plain string.
        """
        params = dict(params or {})
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            known = ", ".join(sorted(self.defaults)) or "(none)"
            raise ValueError(f"{self.path}: unknown scene parameter(s) {unknown}; "
                             f"the file declares <default> for: {known}")
        merged = dict(self.defaults)
        for key, value in params.items():
            if isinstance(value, bool):
                text = "true" if value else "false"
            elif isinstance(value, (int, float)):
                if value != value or value in (float("inf"), float("-inf")):
                    raise ValueError(f"{self.path}: scene parameter {key}={value!r} is not finite")
                text = repr(float(value)) if isinstance(value, float) else str(value)
            elif isinstance(value, str):
                text = value.strip()
                _check_same_kind(self.path, key, self.defaults[key], text)
            else:
                raise ValueError(f"{self.path}: scene parameter {key} must be a number or string, "
                                 f"got {type(value).__name__}")
            merged[key] = text
        return merged

    def digest(self) -> str:
        """SHA-256 over the scene file's bytes and every referenced asset's bytes (hex)."""
        h = hashlib.sha256()
        h.update(self.path.read_bytes())
        for a in self.assets:
            h.update(b"\0" + str(a.relative_to(self.path.parent) if a.is_relative_to(self.path.parent)
                                   else a).encode() + b"\0")
            h.update(a.read_bytes())
        return h.hexdigest()


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_same_kind(path: Path, key: str, default: str, text: str) -> None:
    if _is_number(default) and not _is_number(text):
        raise ValueError(f"{path}: scene parameter {key}={text!r} must be a number "
                         f"(the default is {default})")


def resolve_scene(scene) -> Path:
    """Scene name or path → absolute path of an existing XML file.

    ``"glasses"`` resolves to ``<scenes>/glasses.xml``; a string containing a path separator or
    ending in ``.xml``, or a :class:`~pathlib.Path`, is taken as a path.

    Raises
    ------
    FileNotFoundError
        If the file does not exist (the message lists the known scene names).
    """
    if isinstance(scene, SceneFile):
        return scene.path
    if not isinstance(scene, (str, os.PathLike)):
        raise ValueError(f"scene must be a name or a path, got {type(scene).__name__}")
    text = os.fspath(scene)
    as_path = isinstance(scene, os.PathLike) or os.sep in text or "/" in text or text.endswith(".xml")
    path = Path(text) if as_path else _scenes_dir() / f"{text}.xml"
    if not path.is_file():
        what = "scene file" if as_path else f"scene {text!r} ({path})"
        raise FileNotFoundError(f"{what} not found; known scenes: {', '.join(scene_names()) or '(none)'}"
                                if not as_path else f"{what} {path} not found")
    return path.resolve()


def _generator_for(scene_dir: Path):
    """The ``make_assets`` module next to a scene file, or None."""
    script = scene_dir / "make_assets.py"
    if not script.is_file():
        return None
    spec = importlib.util.spec_from_file_location(f"_lfsim_make_assets_{abs(hash(str(script)))}", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def ensure_assets(sf: SceneFile) -> list[Path]:
    """Generate the scene's missing assets with the ``make_assets.py`` beside it.

    Returns the paths written. Raises FileNotFoundError naming the scene and the asset if an
    asset is missing and no generator knows it.
    """
    missing = [a for a in sf.assets if not a.is_file()]
    if not missing:
        return []
    with _ASSET_LOCK:
        missing = [a for a in sf.assets if not a.is_file()]
        gen = _generator_for(sf.path.parent) if missing else None
        names = []
        for a in missing:
            rel = a.relative_to(sf.path.parent).as_posix() if a.is_relative_to(sf.path.parent) else None
            if gen is None or rel not in getattr(gen, "ASSETS", {}):
                raise FileNotFoundError(f"{sf.path}: referenced file {a} does not exist "
                                        "(and scenes/make_assets.py does not make it)")
            names.append(rel)
        return list(gen.build(names, root=sf.path.parent)) if names else []


def load_scene_file(scene, *, make_assets: bool = True) -> SceneFile:
    """Resolve and parse a scene file: its ``<default>`` parameters and referenced files.

    Parameters
    ----------
    scene : str or Path or SceneFile
        Scene name or path (see :func:`resolve_scene`).
    make_assets : bool
        Generate missing meshes/textures (see :func:`ensure_assets`).

    Raises
    ------
    FileNotFoundError
        Missing scene file or referenced asset.
    ValueError
        Malformed XML (with the line), not a Mitsuba scene, or a ``<default>`` without
        name/value.
    """
    if isinstance(scene, SceneFile):
        sf = scene
    else:
        path = resolve_scene(scene)
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise ValueError(f"{path}: malformed scene XML: {exc}") from None
        if root.tag != "scene":
            raise ValueError(f"{path}: not a Mitsuba scene (root element <{root.tag}>, expected <scene>)")
        defaults: dict[str, str] = {}
        for el in root.iter("default"):
            name, value = el.get("name"), el.get("value")
            if not name or value is None:
                raise ValueError(f"{path}: <default> needs both name and value attributes, got {el.attrib}")
            defaults[name] = value
        assets = []
        for el in root.iter("string"):
            if el.get("name") == "filename":
                value = el.get("value", "")
                if "$" in value:
                    raise ValueError(f"{path}: file names with parameters ({value!r}) are not supported: "
                                     "the cache needs to know every referenced file")
                assets.append((path.parent / value).resolve())
        sf = SceneFile(path=path, defaults=defaults, assets=tuple(dict.fromkeys(assets)))
    if make_assets:
        ensure_assets(sf)
    return sf
