"""Every numeric setting has a domain checked at load: hostile values (a table of them) give
``FILE:LINE: key: what was expected, got what``; every mistake of a file is reported, not only the first."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, Union, get_args, get_origin, get_type_hints

import pytest

from alphanav.estimator.domain import domain_of
from alphanav.tools.daemon import check
from alphanav.tools.daemon.config import DaemonConfig, parse_config
from alphanav.tools.daemon.tomlmap import ConfigError
from tests.tools.test_daemon_config import BASE

BASE_LINES = len(BASE.splitlines())


def _numeric(tp: Any) -> bool:
    if tp in (int, float):
        return True
    if get_origin(tp) in (Union, types.UnionType, tuple):
        return any(_numeric(a) for a in get_args(tp) if a is not type(None) and a is not Ellipsis)
    return False


def _dataclasses(tp: Any, seen: set[type]) -> None:
    if isinstance(tp, type) and dataclasses.is_dataclass(tp) and tp not in seen:
        seen.add(tp)
        for t in get_type_hints(tp).values():
            _dataclasses(t, seen)
    for a in get_args(tp):
        _dataclasses(a, seen)


def test_every_numeric_setting_of_every_section_declares_a_domain() -> None:
    seen: set[type] = set()
    _dataclasses(DaemonConfig, seen)
    assert len(seen) > 15
    missing = [
        f"{cls.__name__}.{f.name}"
        for cls in seen
        for f in dataclasses.fields(cls)
        if _numeric(get_type_hints(cls)[f.name]) and domain_of(f) is None
    ]
    assert missing == []


# (the line added to [estimator] or its tables, the message after "alphanav.toml:LINE: ")
HOSTILE = [
    ("init", "levelling_window_s = nan", "expected a finite number within [0, 60] s (0: start level), got nan"),
    ("init", "levelling_window_s = 1e308", "expected a finite number within [0, 60] s (0: start level), got 1e+308"),
    ("init", "velocity_std_mps = inf", "expected a finite number within (0, 1000] m/s, got inf"),
    ("init", "velocity_std_mps = -10", "expected a finite number within (0, 1000] m/s, got -10.0"),
    ("init", "lat_deg = 1000", "expected a finite number within [-90, 90] deg, got 1000.0"),
    ("init", "heading_deg = nan", "expected a finite number within [-360, 360] deg, got nan"),
    ("noise", "accel_noise_density = nan", "expected a finite number > 0 m/s^2/sqrt(Hz), got nan"),
    ("noise", "gyro_rate_hz = -1000", "expected a finite number within (0, 1000000] Hz, got -1000.0"),
    ("gates", "gps_reset_after_s = -1", "expected a finite number > 0 s, got -1.0"),
    ("limits", "max_speed_mps = nan", "expected a finite number > 0 m/s, got nan"),
    ("timing", "max_step_s = 0", "expected a finite number within (0, 10] s, got 0.0"),
    ("covariance", "propagation_decimation = 0", "expected an integer within 1..100000, got 0"),
]


@pytest.mark.parametrize(("table", "line", "message"), HOSTILE, ids=[c[1] for c in HOSTILE])
def test_a_value_outside_its_domain_names_file_line_key_and_domain(table: str, line: str, message: str) -> None:
    text = BASE + f"\n[estimator.{table}]\n{line}\n"
    with pytest.raises(ConfigError) as err:
        parse_config(text, "alphanav.toml")
    key = line.split(" = ", maxsplit=1)[0]
    assert str(err.value) == f"alphanav.toml:{BASE_LINES + 3}: estimator.{table}.{key}: {message}"


MANY = (
    BASE
    + """
[estimator.init]
lat_deg = 1000
heading_deg = nan

[estimator.noise]
gyro_rate_hz = "fast"

[pipeline_x]
a = 1

[log]
summary_period_s = -1
"""
)


def test_every_mistake_of_a_file_is_reported_in_file_order() -> None:
    with pytest.raises(ConfigError) as err:
        parse_config(MANY, "alphanav.toml")
    n = BASE_LINES
    assert str(err.value).splitlines() == [
        f"alphanav.toml:{n + 3}: estimator.init.lat_deg: expected a finite number within [-90, 90] deg, got 1000.0",
        f"alphanav.toml:{n + 4}: estimator.init.heading_deg: expected a finite number within [-360, 360] deg, got nan",
        f"alphanav.toml:{n + 7}: estimator.noise.gyro_rate_hz: expected a number, got 'fast'",
        f"alphanav.toml:{n + 9}: pipeline_x: unknown key (known here: can, estimator, log, mavlink, mavlink_out, "
        "output, pipeline, realtime, ros2, zenoh)",
        f"alphanav.toml:{n + 13}: log.summary_period_s: expected a finite number >= 0 s (0: none), got -1.0",
    ]
    assert len(err.value.errors) == 5


def test_check_config_prints_every_mistake(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(MANY)
    parser = argparse.ArgumentParser()
    check.configure(parser)
    assert check.run(parser.parse_args([str(path)])) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "alphanav check-config: 5 mistakes:"
    assert len(err) == 6 and all(line.startswith(f"  {path}:") for line in err[1:])


def test_a_domain_is_checked_in_code_too() -> None:
    from alphanav.estimator.config import InitConfig

    with pytest.raises(ValueError, match=r"lat_deg: expected .* got 1000; heading_deg: expected .* got nan"):
        InitConfig(lat_deg=1000, heading_deg=float("nan"))
    assert typing.get_type_hints(InitConfig)["lat_deg"] is float


def test_the_domains_document_is_current() -> None:
    from alphanav.tools.daemon import domains_doc

    assert (
        domains_doc.DOC.read_text() == domains_doc.text()
    )  # else: python -m alphanav.tools.daemon.domains_doc --write
    keys = [k for k, _, _ in domains_doc.rows()]
    assert "estimator.init.lat_deg" in keys and "mavlink[].gps[].uere_m" in keys and "can[].bus.reopen_max_s" in keys


# (the JSON5 text of a Zenoh configuration file, what the message must say)
BAD_ZENOH_FILES = [
    ("{listen: {endpoints: [}\n", "line 1, column 23: expected array"),
    ('{listen: {endpoints: ["tcp/"]}}\n', "Endpoints must be of the form <protocol>/<address>"),
    ('{listen: {endpoints: ["garbage://x"]}}\n', "unknown protocol 'garbage:'"),
]


@pytest.mark.parametrize(("json5", "words"), BAD_ZENOH_FILES, ids=["json5 syntax", "endpoint form", "protocol"])
def test_a_bad_zenoh_file_is_refused_at_check_time_without_rust_paths(tmp_path: Path, json5: str, words: str) -> None:
    path = tmp_path / "zenoh.json5"
    path.write_text(json5)
    with pytest.raises(ConfigError) as err:
        parse_config(BASE + f'\n[zenoh]\nzenoh_config_file = "{path}"\n', "alphanav.toml")
    text = str(err.value)
    assert text.startswith(f"alphanav.toml:{BASE_LINES + 2}: zenoh: ") and words in text, text
    assert ".rs:" not in text and ".cargo" not in text and "\n" not in text


@pytest.mark.parametrize("endpoint", ["garbage://x", "foo/bar", "tcp"])
def test_an_endpoint_zenoh_cannot_link_is_refused_at_check_time(endpoint: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config(BASE + f'\n[zenoh]\nlisten = ["{endpoint}"]\n', "alphanav.toml")
    line = str(err.value).split(":")[1]
    assert int(line) in (BASE_LINES + 2, BASE_LINES + 3) and ": zenoh" in str(err.value)  # [zenoh] or its listen
    assert "protocol" in str(err.value) or "<protocol>/<address>" in str(err.value)
