"""AMCL parameter files (nav2's ``amcl: ros__parameters:`` yaml, ROS 1 amcl's ``laser_*`` /
``odom_*`` names, and this project's flat file), read into and written from the models'
parameter objects: the one place where files and models meet.

``laser_model_type`` is honoured both ways: a file that says ``beam`` gives
:class:`~sensormodels.BeamParams`, ``likelihood_field`` or ``likelihood_field_prob`` gives
:class:`~sensormodels.LikelihoodFieldParams`; a file without the key is an error naming it, and
so is a file whose model is not the one asked for. A named preset
(:data:`sensormodels.presets.NAMED`) holds both models' values and gives whichever is asked.
Keys a file leaves out come from a base preset (nav2's own defaults unless the caller says).

Deviation from nav2: nav2 combines its (unnormalised) beam terms as ``1 + sum pz^3``; here the
weights are normalised and the beams multiplied ([PR] Table 6.1). So the nav2 and ROS 1 files
take the laser's numbers from a translation (:mod:`sensormodels.nav2.export`) where one is
given, and the library's own file keeps the learned model.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .. import presets
from ..errors import FileFormatError, InvalidArgumentError
from ..models.beam import BeamParams
from ..models.likelihood_field import LikelihoodFieldParams
from ..models.motion_odometry import OdometryMotionModel
from ..nav2.scoring import Nav2Laser
from .files import atomic

#: laser_model_type values and the parameter object each gives.
LASER_MODELS: dict[str, type[BeamParams] | type[LikelihoodFieldParams]] = {
    "beam": BeamParams,
    "likelihood_field": LikelihoodFieldParams,
    "likelihood_field_prob": LikelihoodFieldParams,
}
#: ROS 1 amcl's names for the keys nav2 names otherwise.
ROS1_NAMES = {
    **{f"laser_{k}": k for k in ("z_hit", "z_short", "z_max", "z_rand")},
    **{f"laser_{k}": k for k in ("sigma_hit", "lambda_short")},
    **{f"odom_alpha{k}": f"alpha{k}" for k in range(1, 6)},
    "laser_max_beams": "max_beams",
}
#: The styles of parameter file :func:`amcl_parameters` writes.
STYLES = ("nav2", "ros1", "flat")
BEAM_KEYS = ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short")
FIELD_KEYS = ("z_hit", "z_rand", "sigma_hit", "laser_likelihood_max_dist")


@dataclass(frozen=True)
class AmclSettings:
    """What an AMCL parameter file says to the filter: the laser model's parameters, the
    odometry model, how many beams to score and the tempering (this project's; 1 in nav2)."""

    laser: BeamParams | LikelihoodFieldParams
    motion: OdometryMotionModel
    max_beams: int | None = presets.NAV2["max_beams"]
    tempering: float = 1.0
    notes: tuple[str, ...] = ()
    """What reading the file changed: weights that did not sum to 1, scaled to."""

    @property
    def laser_model_type(self) -> str:
        """``beam`` or ``likelihood_field``, as nav2 spells it."""
        return "beam" if isinstance(self.laser, BeamParams) else "likelihood_field"


def model_type(name: str | None) -> str | None:
    """A model name as the command line spells it (``likelihood-field``) or nav2 does, in
    nav2's spelling; None stays None."""
    if name is None:
        return None
    spelled = name.replace("-", "_")
    if spelled not in LASER_MODELS:
        raise InvalidArgumentError(
            f"model: {name!r}; expected one of {', '.join(sorted(LASER_MODELS))}"
        )
    return "beam" if spelled == "beam" else "likelihood_field"


def _document(path: Path) -> dict[str, Any]:
    """The parameter mapping of a yaml file: nav2's ``amcl: ros__parameters:`` unwrapped,
    ROS 1 names translated."""
    try:
        doc = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise FileFormatError(path, f"not a yaml parameter file ({exc})") from None
    if isinstance(doc, dict) and "amcl" in doc:
        node = doc["amcl"] or {}
        doc = node.get("ros__parameters", {}) if isinstance(node, dict) else None
    if not isinstance(doc, dict):
        raise FileFormatError(path, "expected a mapping of AMCL parameters")
    return {ROS1_NAMES.get(str(k), str(k)): v for k, v in doc.items()}


def _number(doc: dict[str, Any], key: str, source: str) -> float:
    return _as_number(doc[key], key, source)


def _as_number(value: Any, key: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidArgumentError(f"{source}: {key}: {value!r}; expected a number")
    return float(value)


def _laser(
    doc: dict[str, Any], kind: str, max_range: float, source: str
) -> tuple[BeamParams | LikelihoodFieldParams, tuple[str, ...]]:
    """The laser model's parameters of ``doc`` and the note of their scaling (:func:`_scaled`);
    the file's laser_max_range where it gives a positive one (nav2: -1 = the scan's), else
    ``max_range``."""
    file_range = doc.get("laser_max_range")
    if file_range is not None and _number(doc, "laser_max_range", source) > 0:
        max_range = float(file_range)
    if LASER_MODELS[kind] is BeamParams:
        w = [_number(doc, k, source) for k in BEAM_KEYS]
        z_small = doc.get("z_small", presets.Z_SMALL)
        z_small = None if z_small is None else _as_number(z_small, "z_small", source)
        notes = _scaled(BEAM_KEYS[:4], w[:4], source)
        slope = _as_number(doc.get("sigma_hit_slope", 0.0), "sigma_hit_slope", source)
        beam = BeamParams(
            w[0], w[1], w[2], w[3], w[4], w[5], max_range, z_small, slope, normalize=bool(notes)
        )
        return beam, notes
    z_hit, z_rand, sigma, distance = (_number(doc, k, source) for k in FIELD_KEYS)
    notes = _scaled(FIELD_KEYS[:2], [z_hit, z_rand], source)
    slope = _as_number(doc.get("sigma_hit_slope", 0.0), "sigma_hit_slope", source)
    field = LikelihoodFieldParams(
        z_hit, z_rand, sigma, max_range, distance, slope, normalize=bool(notes)
    )
    return field, notes


def _scaled(keys: tuple[str, ...], weights: list[float], source: str) -> tuple[str, ...]:
    """The note that the weights will be scaled to sum to 1, where they do not (nav2 reads them
    as they are, its terms unnormalised; the library's models are mixtures); weights that already
    sum to 1 (a file written here) are kept bit for bit."""
    total = sum(weights)
    if abs(total - 1) <= 1e-9:
        return ()
    return (f"{source}: {' + '.join(keys)} = {total:g}; scaled to sum to 1",)


def _filter(doc: dict[str, Any], source: str) -> tuple[OdometryMotionModel, int | None, float]:
    """The filter's settings of ``doc``: odometry noise, beams (None: every beam), tempering."""
    alphas = [_number(doc, f"alpha{k}", source) for k in range(1, 5)]
    beams = _number(doc, "max_beams", source)
    if not beams.is_integer():
        raise InvalidArgumentError(f"{source}: max_beams: {beams}; expected an integer")
    beams = int(beams)
    return (
        OdometryMotionModel(*alphas),
        beams if beams > 0 else None,
        _number(doc, "tempering", source),
    )


def settings_from(doc: dict[str, Any], kind: str, max_range: float, source: str) -> AmclSettings:
    """The settings of a complete parameter document for laser model ``kind``."""
    try:
        laser, notes = _laser(doc, kind, max_range, source)
        return AmclSettings(laser, *_filter(doc, source), notes)
    except KeyError as exc:
        raise InvalidArgumentError(f"{source}: missing {exc.args[0]}") from None


def settings_for(
    laser: BeamParams | LikelihoodFieldParams, doc: dict[str, Any] | None = None
) -> AmclSettings:
    """``laser`` with the filter settings (odometry noise, beams, tempering) of ``doc``,
    default this project's tracking preset: a fitted model put into a filter."""
    try:
        return AmclSettings(laser, *_filter({**presets.TRACKING, **(doc or {})}, "settings"))
    except KeyError as exc:
        raise InvalidArgumentError(f"settings: missing {exc.args[0]}") from None


def read_amcl(
    spec: str | Path,
    max_range: float,
    model: str | None = None,
    base: dict[str, Any] | None = None,
) -> AmclSettings:
    """The settings of a preset name (:data:`sensormodels.presets.NAMED`) or a parameter file.

    ``model`` (``beam`` / ``likelihood_field``, or None for the file's) must be the file's
    ``laser_model_type``; keys the file leaves out come from ``base`` (default nav2's
    defaults); ``max_range`` is the sensor's, used where the file gives no laser_max_range."""
    kind = model_type(model)
    if str(spec) in presets.NAMED:
        by_model = presets.NAMED[str(spec)]
        kind = kind or str(by_model["likelihood_field"]["laser_model_type"])
        return settings_from(by_model[kind], kind, max_range, str(spec))
    path = Path(spec)
    if not path.is_file():
        raise InvalidArgumentError(
            f"params: {spec}: not a file, nor one of {', '.join(presets.NAMED)}"
        )
    doc = _document(path)
    said = doc.get("laser_model_type")
    if said is None:
        raise FileFormatError(path, "laser_model_type: missing; expected beam or likelihood_field")
    if not isinstance(said, str) or said not in LASER_MODELS:
        raise FileFormatError(
            path, f"laser_model_type: {said!r}; expected one of {', '.join(LASER_MODELS)}"
        )
    if kind is not None and model_type(str(said)) != kind:
        raise InvalidArgumentError(
            f"{path}: laser_model_type: {said}, but the {kind} model was asked for "
            "(leave the model out to use the file's)"
        )
    try:
        return settings_from({**(base or presets.NAV2), **doc}, str(said), max_range, str(path))
    except InvalidArgumentError as exc:
        # A bad value in the file is the file's fault (exit status 3), not the command line's.
        raise FileFormatError(path, str(exc).removeprefix(f"{path}: ")) from None


def amcl_parameters(
    settings: AmclSettings,
    style: str = "nav2",
    nav2_laser: Nav2Laser | None = None,
    nav2_alphas: dict[str, float] | None = None,
) -> dict[str, Any]:
    """The parameter document of ``settings`` in ``style``: ``nav2`` (``amcl: ros__parameters:``,
    nav2's keys only, every value a float where nav2 declares a double: ROS 2 refuses an integer
    there), ``ros1`` (ROS 1 amcl's flat ``laser_*`` / ``odom_*`` names, ``odom_model_type: diff``)
    or ``flat`` (this project's file, with ``z_small`` and ``tempering``). ``nav2_laser`` (a
    translation, :func:`sensormodels.nav2.translate`) gives the laser's numbers and model type
    of the nav2 and ROS 1 files in place of the learned model's, and ``nav2_alphas`` (nav2's
    names; :mod:`sensormodels.nav2.sharpness`) their alphas."""
    if style not in STYLES:
        raise InvalidArgumentError(f"style: {style!r}; expected one of {', '.join(STYLES)}")
    laser = settings.laser
    slope = laser.sigma_hit_slope
    if style != "flat" and nav2_laser is None and slope > 0:
        raise InvalidArgumentError(
            f"settings: a sigma_hit_slope of {slope:g} has no {style} name (nav2's laser models "
            "have one sigma_hit): translate it (sensormodels.nav2.translate) or write the flat file"
        )
    doc: dict[str, Any] = {"laser_model_type": settings.laser_model_type}
    if nav2_laser is not None and style != "flat":
        doc = nav2_laser.document()
    elif isinstance(laser, BeamParams):
        doc.update({k: float(getattr(laser, k)) for k in BEAM_KEYS})
    else:
        doc.update({k: float(getattr(laser, k)) for k in FIELD_KEYS[:3]})
        doc["laser_likelihood_max_dist"] = laser.max_distance
    doc["laser_max_range"] = float(laser.max_range)
    doc.update(settings.motion.document())
    if nav2_alphas is not None and style != "flat":
        doc.update({k: float(v) for k, v in nav2_alphas.items()})
    if style == "flat":
        doc["max_beams"] = int(settings.max_beams or 0)
        if isinstance(laser, BeamParams):
            doc["z_small"] = laser.z_small
        doc["sigma_hit_slope"] = float(laser.sigma_hit_slope)
        return doc | {"tempering": float(settings.tempering)}
    # nav2 and ROS 1 have no "every beam": max_beams is a count (leave theirs in place).
    if settings.max_beams is not None:
        doc["max_beams"] = int(settings.max_beams)
    if style == "nav2":
        return {"amcl": {"ros__parameters": doc}}
    ros1 = {nav2: name for name, nav2 in ROS1_NAMES.items()}
    return {ros1.get(k, k): v for k, v in doc.items()} | {"odom_model_type": "diff"}


def write_amcl(
    path: str | Path,
    settings: AmclSettings,
    style: str = "nav2",
    nav2_laser: Nav2Laser | None = None,
    nav2_alphas: dict[str, float] | None = None,
) -> Path:
    """Write :func:`amcl_parameters` of ``settings`` in ``style`` to ``path`` (yaml); returns
    the path."""
    out = Path(path)
    doc = amcl_parameters(settings, style, nav2_laser, nav2_alphas)
    with atomic(out) as tmp:
        tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


def parameter_document(path: str | Path) -> dict[str, Any]:
    """The parameters of a nav2, ROS 1 or flat amcl file under nav2's names, as written: what
    nav2 mode reads (:func:`sensormodels.nav2.filter.nav2_filter`)."""
    file = Path(path)
    if not file.is_file():
        raise InvalidArgumentError(f"params: {path}: not a file")
    return _document(file)
