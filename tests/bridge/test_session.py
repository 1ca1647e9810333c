"""Session configuration: explicit settings over a Zenoh JSON5 file, conflicts reported, real sessions opened."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from alphanav.bridge.session import (
    SessionConfig,
    SessionConfigError,
    SessionError,
    open_session,
    open_sessions,
    resolve_config,
)
from alphanav.bridge.testing import loopback_endpoint, wait_until


def _get(resolved, key: str):  # type: ignore[no-untyped-def]
    return json.loads(resolved.config.get_json(key))


def test_explicit_settings_reach_the_zenoh_config() -> None:
    resolved = resolve_config(
        SessionConfig(
            mode="client",
            connect=("tcp/127.0.0.1:7447", "tcp/127.0.0.2:7447"),
            listen=(),
            multicast_scouting=False,
        )
    )
    assert resolved.mode == "client"
    assert _get(resolved, "mode") == "client"
    assert _get(resolved, "connect/endpoints") == ["tcp/127.0.0.1:7447", "tcp/127.0.0.2:7447"]
    assert _get(resolved, "listen/endpoints") == []
    assert _get(resolved, "scouting/multicast/enabled") is False
    assert resolved.conflicts == ()


def test_unset_settings_keep_zenoh_defaults() -> None:
    resolved = resolve_config(SessionConfig())
    assert resolved.mode == "peer"
    assert _get(resolved, "connect/endpoints") == []


def test_the_json5_file_passes_through_unchanged(tmp_path: Path) -> None:
    # Settings alphanav knows nothing of (TLS, access control, queue sizes) reach Zenoh as written.
    path = tmp_path / "zenoh.json5"
    path.write_text(
        """{
          // a comment, as JSON5 allows
          mode: "client",
          connect: { endpoints: ["tls/router.example:7447"] },
          transport: {
            link: {
              tls: { root_ca_certificate: "/etc/alphanav/ca.pem", enable_mtls: true },
              tx: { queue: { size: { real_time: 8 } } },
            },
            auth: { usrpwd: { user: "uav1", password: "secret" } },
          },
          access_control: { enabled: true, default_permission: "deny" },
        }"""
    )
    resolved = resolve_config(SessionConfig(zenoh_config_file=str(path)))
    assert resolved.mode == "client"
    assert _get(resolved, "connect/endpoints") == ["tls/router.example:7447"]
    assert _get(resolved, "transport/link/tls/root_ca_certificate") == "/etc/alphanav/ca.pem"
    assert _get(resolved, "transport/link/tls/enable_mtls") is True
    assert _get(resolved, "transport/link/tx/queue/size/real_time") == 8
    assert _get(resolved, "transport/auth/usrpwd/user") == "uav1"
    assert _get(resolved, "access_control/enabled") is True
    assert resolved.conflicts == ()


def test_explicit_settings_win_over_the_file_and_each_conflict_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "zenoh.json5"
    path.write_text(
        '{ mode: "client", connect: { endpoints: ["tcp/10.0.0.1:7447"] }, scouting: { multicast: { enabled: true } } }'
    )
    resolved = resolve_config(
        SessionConfig(
            zenoh_config_file=str(path),
            mode="client",  # same as the file: no conflict
            connect=("tcp/10.0.0.2:7447",),
            multicast_scouting=False,
        )
    )
    assert _get(resolved, "connect/endpoints") == ["tcp/10.0.0.2:7447"]
    assert _get(resolved, "scouting/multicast/enabled") is False
    assert len(resolved.conflicts) == 2
    connect_conflict = next(c for c in resolved.conflicts if c.startswith("connect/endpoints"))
    assert "tcp/10.0.0.1:7447" in connect_conflict and "tcp/10.0.0.2:7447" in connect_conflict
    assert str(path) in connect_conflict
    assert any(c.startswith("scouting/multicast/enabled") for c in resolved.conflicts)


def test_open_session_logs_conflicts(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "zenoh.json5"
    path.write_text('{ scouting: { multicast: { enabled: true } }, listen: { endpoints: ["tcp/127.0.0.1:0"] } }')
    with caplog.at_level(logging.WARNING, logger="alphanav.bridge.session"):
        session = open_session(SessionConfig(zenoh_config_file=str(path), multicast_scouting=False))
        session.close()
    assert any("scouting/multicast/enabled" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "server"}, "mode 'server' is not one of peer, client, router"),
        ({"connect": ("127.0.0.1:7447",)}, "not of the form <protocol>/<address>"),
        ({"listen": "tcp/127.0.0.1:7447"}, "must be a list of endpoint strings"),
        ({"multicast_scouting": "no"}, "must be true or false"),
    ],
)
def test_bad_settings_are_refused_clearly(kwargs: dict, message: str) -> None:
    with pytest.raises(SessionConfigError, match=message):
        SessionConfig(**kwargs)


def test_a_client_with_nothing_to_connect_to_is_refused() -> None:
    with pytest.raises(SessionConfigError, match="client needs at least one router"):
        resolve_config(SessionConfig(mode="client", multicast_scouting=False))


def test_file_problems_are_reported_with_the_path(tmp_path: Path) -> None:
    with pytest.raises(SessionConfigError, match="does not exist"):
        resolve_config(SessionConfig(zenoh_config_file=str(tmp_path / "missing.json5")))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: 'peer', no_such_setting: 1 }")
    with pytest.raises(SessionConfigError, match="no_such_setting"):
        resolve_config(SessionConfig(zenoh_config_file=str(bad)))


def test_sessions_open_on_loopback_and_are_tracked_until_closed() -> None:
    endpoint = loopback_endpoint()
    listener = open_session(SessionConfig(listen=(endpoint,), multicast_scouting=False))
    try:
        with open_session(SessionConfig(connect=(endpoint,), listen=(), multicast_scouting=False)) as dialer:
            assert listener in open_sessions() and dialer in open_sessions()
            assert wait_until(lambda: listener.info.peers_zid() != [], 5.0)
            assert dialer.info.peers_zid() == [listener.zid()]
        assert dialer not in open_sessions()
    finally:
        listener.close()
    assert listener not in open_sessions()


def test_a_client_whose_router_is_unreachable_fails_to_open() -> None:
    with pytest.raises(SessionError, match="mode client"):
        open_session(SessionConfig(mode="client", connect=(loopback_endpoint(),), multicast_scouting=False, listen=()))
