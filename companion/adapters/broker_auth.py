"""Credentials and the topic ACL of the embedded broker, made per run for ``--mock``/``sitl-mock run``.

The embedded amqtt broker enforces what ``docs/mosquitto/`` makes mosquitto enforce for a real
fleet: no anonymous clients, one user per tracker (``uav<S>``), and each user may publish only
in its own subtree ``uavtrack/+/uav/<S>/+`` while reading the whole fleet's. The broker is the
first line only: companions still verify every payload's signature (``protocol/peer_auth.py``).

The password file holds argon2 hashes (amqtt's ``FileAuthPlugin`` format, made with ``pwdlib``,
which amqtt depends on); the plain passwords are handed to the companions through the
``UAVTRACK_MQTT_PASSWORD`` environment variable, never on a command line (``ps`` shows those).
Both files live in the run's temporary key folder, never in a run folder.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import secrets
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.errors import ConfigError

#: The file names in the run's key folder.
PASSWORD_FILE = "broker-passwd"
ACL_FILE = "broker-acl.json"
#: The plain passwords by sysid, for a launcher in another process (``sitl-mock run``).
PASSWORDS_FILE = "broker-passwords.json"
#: Where a companion reads its broker password from (its ``--password`` default).
PASSWORD_ENV = "UAVTRACK_MQTT_PASSWORD"


def fleet_username(sysid: int) -> str:
    """The broker user of tracker ``sysid`` (the shipped mosquitto ACL uses the same names)."""
    return f"uav{sysid}"


#: The live map's read-only user (``companion/view/``): it may subscribe to the fleet's topics
#: and publish nothing, so a leaked viewer password cannot speak on the bus.
VIEWER_USERNAME = "viewer"
#: The viewer's plain password in the run's key folder (beside ``PASSWORDS_FILE``).
VIEWER_PASSWORD_FILE = "broker-viewer-password"


def fleet_acl(sysids: Iterable[int]) -> dict[str, dict[str, list[str]]]:
    """The topic ACL of a fleet: amqtt's ``acl`` (subscribe) and ``publish_acl`` tables.

    The viewer has no ``publish_acl`` entry: amqtt refuses a user's publish when its list is
    empty or missing.
    """
    users = {s: fleet_username(s) for s in sysids}
    return {
        "acl": {user: ["uavtrack/#"] for user in [*users.values(), VIEWER_USERNAME]},
        "publish_acl": {user: [f"uavtrack/+/uav/{s}/+"] for s, user in users.items()},
    }


#: A tracker's MQTT client id: ``uavtrack-<mission>-<sysid>-<epoch>-<token>``.
#: ``tracker_client_id``'s shape, read from the right: the 16 hex digits of the secret, the
#: epoch, the sysid. Read from the left, an all-digit secret (1 id in ~1 900) made the epoch look
#: like the sysid and refused a tracker its own id.
_TRACKER_CLIENT_ID = re.compile(r"uavtrack-.+-(?P<sysid>[0-9]+)-[0-9]+-[0-9a-f]{16}")
#: The same without the secret: what a guesser would try, still a tracker's.
_GUESSED_TRACKER_CLIENT_ID = re.compile(r"uavtrack-.+-(?P<sysid>[0-9]+)-[0-9]+")


def tracker_client_id(mission: str, sysid: int, epoch: int) -> str:
    """A new MQTT client id for tracker ``sysid``, with 64 random bits nobody can guess.

    The client id must be a secret on amqtt: amqtt 0.12 deletes the subscriptions of a
    clean-session client id *before* it authenticates the client presenting it, so anyone who
    knows a tracker's id can deafen it with one refused CONNECT (``tests/adapters/
    test_broker_auth.py`` shows it). The mission, sysid and epoch stay in it for broker logs.
    """
    return f"uavtrack-{mission}-{sysid}-{epoch}-{secrets.token_hex(8)}"


def client_id_allowed(username: str | None, client_id: str | None) -> bool | None:
    """Whether ``username`` may use ``client_id``: no user may take over a tracker's session.

    MQTT gives a client id to whoever presents it last, so with a fleet user's password one
    could knock another tracker off the broker again and again (mosquitto's answer,
    ``use_username_as_clientid``, is in ``docs/mosquitto/``). A client id shaped like a
    tracker's (``tracker_client_id``) must belong to that tracker's user.

    Returns:
        False for a tracker's client id under another user (or no user); None (no opinion, the
        password check decides) for any other client id.
    """
    match = _TRACKER_CLIENT_ID.fullmatch(client_id or "") or _GUESSED_TRACKER_CLIENT_ID.fullmatch(
        client_id or ""
    )
    if match is None:
        return None
    return username == fleet_username(int(match["sysid"]))


@dataclass(frozen=True)
class BrokerAuth:
    """The files an embedded broker needs, and each tracker's password.

    Attributes:
        password_file: ``user:argon2-hash`` lines.
        acl_file: the JSON of ``fleet_acl``.
        passwords: sysid -> the plain password of ``fleet_username(sysid)``.
        viewer_password: the plain password of ``VIEWER_USERNAME`` (read-only).
    """

    password_file: Path
    acl_file: Path
    passwords: Mapping[int, str]
    viewer_password: str = ""

    def client_env(self, sysid: int) -> dict[str, str]:
        """Environment variables that give tracker ``sysid``'s companion its password."""
        return {PASSWORD_ENV: self.passwords[sysid]}


def make_broker_auth(folder: Path, sysids: Iterable[int]) -> BrokerAuth:
    """Make a password per tracker and write the broker's files into ``folder`` (mode 0600).

    Raises:
        ModuleNotFoundError: pwdlib (installed with amqtt, the ``[sim]`` extra) is missing.
    """
    from pwdlib import PasswordHash
    from pwdlib.hashers.argon2 import Argon2Hasher

    hasher = PasswordHash((Argon2Hasher(),))
    members = sorted(set(sysids))
    passwords = {s: secrets.token_urlsafe(18) for s in members}
    viewer_password = secrets.token_urlsafe(18)
    lines = [f"{fleet_username(s)}:{hasher.hash(passwords[s])}\n" for s in members]
    lines.append(f"{VIEWER_USERNAME}:{hasher.hash(viewer_password)}\n")
    password_file = folder / PASSWORD_FILE
    acl_file = folder / ACL_FILE
    _write_private(password_file, "".join(lines))
    _write_private(acl_file, json.dumps(fleet_acl(members), indent=2) + "\n")
    _write_private(folder / PASSWORDS_FILE, json.dumps({str(s): p for s, p in passwords.items()}))
    _write_private(folder / VIEWER_PASSWORD_FILE, viewer_password)
    return BrokerAuth(password_file, acl_file, passwords, viewer_password)


def load_broker_auth(folder: Path) -> BrokerAuth:
    """The files ``make_broker_auth`` wrote into ``folder`` (read back by another process).

    Raises:
        ConfigError: the passwords file is missing or not ``{"<sysid>": "<password>"}``.
    """
    path = folder / PASSWORDS_FILE
    try:
        data: Any = json.loads(path.read_text(encoding="utf-8"))
        passwords = {int(s): p for s, p in data.items() if isinstance(p, str)}
        if len(passwords) != len(data):
            raise ValueError("a password is not a string")
    except (OSError, ValueError, AttributeError) as exc:
        raise ConfigError(str(path), "", f"cannot read the broker passwords: {exc}") from None
    viewer = folder / VIEWER_PASSWORD_FILE
    viewer_password = viewer.read_text(encoding="utf-8") if viewer.exists() else ""
    return BrokerAuth(folder / PASSWORD_FILE, folder / ACL_FILE, passwords, viewer_password)


def load_acl(path: Path) -> dict[str, dict[str, list[str]]]:
    """Read an ACL file written by ``make_broker_auth`` (the broker child's side).

    Raises:
        ConfigError: unreadable, not JSON, or not ``{"acl": {...}, "publish_acl": {...}}`` of
            user -> list of topic filters.
    """
    try:
        data: Any = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(str(path), "", f"cannot read the broker ACL: {exc}") from None
    if not isinstance(data, dict) or set(data) != {"acl", "publish_acl"}:
        raise ConfigError(str(path), "", "expected exactly the keys acl and publish_acl")
    for key, table in data.items():
        if not isinstance(table, dict) or not all(
            isinstance(user, str)
            and isinstance(topics, list)
            and all(isinstance(t, str) for t in topics)
            for user, topics in table.items()
        ):
            raise ConfigError(str(path), key, "expected a table of user -> list of topic filters")
    return data


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as file:
        file.write(text)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m companion.adapters.broker_auth DIR SYSID [SYSID ...]``: a run's broker users."""
    parser = argparse.ArgumentParser(
        prog="python -m companion.adapters.broker_auth",
        description="Make the embedded broker's users, passwords and ACL for one run.",
    )
    parser.add_argument("directory", type=Path, help="an existing private folder")
    parser.add_argument("sysids", type=int, nargs="+", help="the trackers' MAVLink sysids")
    args = parser.parse_args(argv)
    try:
        made = make_broker_auth(args.directory, args.sysids)
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"users {' '.join(fleet_username(s) for s in made.passwords)} in {made.password_file}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
