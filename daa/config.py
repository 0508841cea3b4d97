"""Settings of ``daa run``: a TOML file (``--config``) and flags, flags win, all validated.

```toml
[run]       scenario, duration_s, fast, vehicle, mode, radar_model, camera_source,
            ownship_source, track_rate_hz, record, status_view
[log]       level, file
[zenoh]     enabled, mode, listen, connect, config
[mavlink]   enabled, url, system_id, component_id, adsb_rate_hz, adsb_max_position_sigma_m,
            adsb_max_speed_sigma_mps, obstacle_range_m, obstacle_rate_hz, signing_key,
            ownship_icao, autopilot_sysid, wait_airborne, collision
[tracker]   any fusion.TrackerSettings field
[alerting]  preset, bands, bands_max_tracks
```

An unknown section or key, a wrong type or a value out of range is a ``ValueError`` that
names the file, the key and what was expected (the command line turns it into one line
and exit code 2). docs/interfaces.md lists every key with its default.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fusion.alerting import PRESETS
from fusion.tracker import TrackerSettings


@dataclass(frozen=True)
class RunConfig:
    scenario: str | None = None  # scenario TOML; None: the built-in demo
    duration_s: float | None = None  # None: the scenario's duration
    fast: bool = False
    vehicle: str = "ownship"
    mode: str = "fused"  # fused | camera | radar
    radar_model: str = "signal"  # signal | measurement
    camera_source: str = "sim"  # sim | external (detections on daa/{v}/input/camera)
    ownship_source: str = "scenario"  # scenario | mavlink
    track_rate_hz: float = 2.0
    record: str | None = None
    status_view: str = "auto"  # auto (on a terminal) | on | off


@dataclass(frozen=True)
class LogConfig:
    level: str = "info"
    file: str | None = None


@dataclass(frozen=True)
class ZenohConfig:
    enabled: bool = True
    mode: str | None = None  # peer | client; None: the config file's, else peer
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config: str | None = None  # a zenoh JSON5 config file (TLS, access control, ...)


@dataclass(frozen=True)
class MavlinkConfig:
    enabled: bool = True
    url: str = "udpout:127.0.0.1:14550"
    system_id: int = 1
    component_id: int = 156  # MAV_COMP_ID_ADSB
    adsb_rate_hz: float = 2.0
    adsb_max_position_sigma_m: float = 30.0
    adsb_max_speed_sigma_mps: float = 1.5
    obstacle_range_m: float = 0.0  # > 0: OBSTACLE_DISTANCE(_3D) for tracks this close
    obstacle_rate_hz: float = 5.0  # the obstacle messages' rate (>= 5, CONTRACT.md 6)
    signing_key: str | None = None
    ownship_icao: int = 0  # the ownship's own ICAO address, never given to a track
    autopilot_sysid: int | None = None  # the ownship's autopilot; None: the first heard
    wait_airborne: bool = True  # --ownship mavlink: start the run once the vehicle flies
    collision: bool = False  # COLLISION for each alerting track (--mavlink-collision)


@dataclass(frozen=True)
class AlertingConfig:
    """Well-clear alerting (docs/alerting.md): the alerter's preset (``auto``: chosen by
    the sensors, DO-365B's non-cooperative one for camera and radar tracks), and the
    DO-365 guidance bands on ``daa/{v}/bands`` (off by default: about 0.1 s of CPU per
    alerted track and second), computed against at most ``bands_max_tracks`` tracks."""

    preset: str = "auto"
    bands: bool = False
    bands_max_tracks: int = 8


@dataclass(frozen=True)
class AppConfig:
    run: RunConfig = field(default_factory=RunConfig)
    log: LogConfig = field(default_factory=LogConfig)
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    mavlink: MavlinkConfig = field(default_factory=MavlinkConfig)
    tracker: TrackerSettings = field(default_factory=TrackerSettings)
    alerting: AlertingConfig = field(default_factory=AlertingConfig)

    def __post_init__(self) -> None:
        validate(self)


_CHOICES = {
    ("run", "mode"): ("fused", "camera", "radar"),
    ("run", "radar_model"): ("signal", "measurement"),
    ("run", "camera_source"): ("sim", "external"),
    ("run", "ownship_source"): ("scenario", "mavlink"),
    ("run", "status_view"): ("auto", "on", "off"),
    ("log", "level"): ("debug", "info", "warning", "error"),
    ("zenoh", "mode"): ("peer", "client"),
    ("alerting", "preset"): ("auto", *sorted(PRESETS)),
}
_CHOICE_FLAGS = {("alerting", "preset"): "--alert-preset"}
#: The longest run accepted: 30 days, beyond the endurance of any aircraft this flies
#: beside (and a bound that keeps every derived count a small integer).
MAX_DURATION_S = 30 * 86400.0
#: (section, key): (low, high, low inclusive, flag); every number must also be finite.
_RANGES = {
    ("run", "duration_s"): (0.0, MAX_DURATION_S, False, "--duration"),
    ("run", "track_rate_hz"): (0.0, 50.0, False, "--track-rate"),
    ("mavlink", "adsb_rate_hz"): (0.0, 50.0, False, "--adsb-rate"),
    ("mavlink", "obstacle_range_m"): (0.0, 1e5, True, "--obstacle-range"),
    ("mavlink", "adsb_max_position_sigma_m"): (0.0, 1e5, False, None),
    ("mavlink", "adsb_max_speed_sigma_mps"): (0.0, 1e3, False, None),
    ("mavlink", "system_id"): (1, 255, True, "--mavlink-sysid"),
    ("mavlink", "component_id"): (0, 255, True, None),
    ("mavlink", "ownship_icao"): (0, 0xFFFFFF, True, None),
    ("mavlink", "obstacle_rate_hz"): (5.0, 50.0, True, None),
    ("mavlink", "autopilot_sysid"): (1, 255, True, "--autopilot-sysid"),
    ("alerting", "bands_max_tracks"): (1, 64, True, None),
}
#: [tracker] numbers are positive, durations at most an hour, the tracker's history at
#: most a minute (it bounds each track's memory); except these, and the signed offsets.
_UNIT_INTERVAL = {("tracker", "init_score"): True, ("tracker", "switch_rate"): False}
_SIGNED = {("tracker", "pairing_rcs_span_offset_db")}
_KEY_SAFE = re.compile(r"^[A-Za-z0-9_.-]+$")


def _in_range(v, lo, hi, lo_inclusive: bool) -> bool:
    return (v >= lo if lo_inclusive else v > lo) and v <= hi


def _check_number(where: str, v, lo, hi, lo_inclusive: bool) -> None:
    if not _in_range(v, lo, hi, lo_inclusive):
        brackets = "[" if lo_inclusive else "("
        raise ValueError(f"{where} must be in {brackets}{lo:g}, {hi:g}], got {v:g}")


def _check_fusion(sec: str, obj) -> None:
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        where = f"[{sec}].{f.name}"
        for x in (v if isinstance(v, tuple) else (v,)):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                continue
            if (sec, f.name) in _SIGNED:
                _check_number(where, x, -1e9, 1e9, True)
            elif (sec, f.name) in _UNIT_INTERVAL:
                _check_number(where, x, 0.0, 1.0, _UNIT_INTERVAL[(sec, f.name)])
            elif f.name == "history_s":
                _check_number(where, x, 0.0, 60.0, False)
            elif f.name.endswith("_s"):
                _check_number(where, x, 0.0, 3600.0, False)
            else:
                _check_number(where, x, 0.0, 1e9, False)


def validate(cfg: AppConfig) -> None:
    """Range and consistency checks (types and finiteness are checked when a table is
    read)."""
    for (sec, key), allowed in _CHOICES.items():
        v = getattr(getattr(cfg, sec), key)
        if v not in allowed and not (v is None and (sec, key) == ("zenoh", "mode")):
            flag = _CHOICE_FLAGS.get((sec, key))
            raise ValueError(f"[{sec}].{key}" + (f" ({flag})" if flag else "")
                             + f" must be one of {', '.join(allowed)}, got {v!r}")
    for (sec, key), (lo, hi, inclusive, flag) in _RANGES.items():
        v = getattr(getattr(cfg, sec), key)
        if v is not None:
            _check_number(f"[{sec}].{key}" + (f" ({flag})" if flag else ""), v, lo, hi,
                          inclusive)
    _check_fusion("tracker", cfg.tracker)
    if not _KEY_SAFE.match(cfg.run.vehicle):
        raise ValueError(f"vehicle id {cfg.run.vehicle!r} must be letters, digits, '_', '.' "
                         "or '-' (it is part of zenoh key expressions)")
    if cfg.run.fast and cfg.run.ownship_source == "mavlink":
        raise ValueError("--fast cannot be combined with --ownship mavlink (a live autopilot "
                         "runs on the wall clock)")
    if not cfg.mavlink.enabled and cfg.run.ownship_source == "mavlink":
        raise ValueError("--ownship mavlink needs MAVLink enabled")


def _convert(value: Any, hint: Any, where: str) -> Any:
    """``value`` from TOML as the type ``hint`` of a settings field."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(value, inner, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{where} must be an array, got {value!r}")
        inner = args[0]
        return tuple(_convert(v, inner, f"{where}[{k}]") for k, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{where} must be a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r}")
        return value
    raise TypeError(f"unsupported settings type {hint!r}")


def _table(cls, base, table: Any, where: str):
    """``base`` (a settings dataclass) with the keys of ``table`` replaced, checked."""
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    changes = {}
    for key, value in table.items():
        if key not in names:
            raise ValueError(f"{where}: unknown key '{key}' (known: {', '.join(sorted(names))})")
        changes[key] = _convert(value, hints[key], f"{where}.{key}")
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> AppConfig:
    """The settings of a TOML file (or the defaults) with ``overrides``
    (``{section: {key: value}}``, from the flags) applied last."""
    data: dict = {}
    src = "defaults"
    if path is not None:
        src = str(path)
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ValueError(f"{path}: cannot read config file ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML ({exc})") from None
    sections = {f.name: f for f in dataclasses.fields(AppConfig)}
    hints = typing.get_type_hints(AppConfig)
    parts = {}
    for name in data:
        if name not in sections:
            raise ValueError(f"{src}: unknown section [{name}] "
                             f"(known: {', '.join(sorted(sections))})")
    for name in sections:
        cls = hints[name]
        value = cls()
        if name in data:
            value = _table(cls, value, data[name], f"{src}: [{name}]")
        if overrides and overrides.get(name):
            value = _table(cls, value, overrides[name], f"option [{name}]")
        parts[name] = value
    try:
        return AppConfig(**parts)
    except ValueError as exc:
        raise ValueError(f"{src}: {exc}" if path is not None else str(exc)) from None
