"""The fleet's key files: one roster of public keys, one private key per tracker.

The roster is TOML, one hex public key (Ed25519, 32 bytes) per sysid::

    # uavtrack fleet roster
    [keys]
    2 = "3b6a27bcceb6a42d62a3a8d02a6f0d73653215771de243a63ac048a18b59da29"
    3 = "..."

Every tracker gets the same roster and only its own private key file: PKCS#8 PEM, unencrypted,
mode 0600 (a key readable by other users of the companion computer is refused). For ``--mock``
and ``sitl-mock run``, ``generate_fleet_keys`` makes a fresh set per run. Every load error is a
``ConfigError`` naming the file, the key (the sysid) and what is wrong.
"""

from __future__ import annotations

import argparse
import os
import re
import stat
import sys
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

from cryptography.exceptions import UnsupportedAlgorithm
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from companion.errors import ConfigError
from companion.protocol.peer_auth import Roster

ROSTER_NAME = "roster.toml"
_HEX_KEY = re.compile(r"^[0-9a-fA-F]{64}$")
_SYSID = re.compile(r"^[1-9][0-9]{0,2}$")
#: Bigger than any real roster (254 lines of 70 bytes): refuse anything else unread.
MAX_ROSTER_BYTES = 64 * 1024
MAX_KEY_FILE_BYTES = 4 * 1024


@dataclass(frozen=True, slots=True)
class FleetKeyFiles:
    """Where ``generate_fleet_keys`` put a fleet's keys.

    Attributes:
        roster: the roster file (every tracker's public key).
        keys: each tracker's private key file, by sysid.
    """

    roster: Path
    keys: dict[int, Path]


class BusAuth(TypedDict, total=False):
    """A bus's authentication arguments, ready to splat into ``MqttBus``/``MemoryBus``."""

    private_key: Ed25519PrivateKey
    roster: Roster
    insecure: bool


def load_bus_auth(
    sysid: int, roster_file: str | Path | None, key_file: str | Path | None, insecure: bool
) -> BusAuth:
    """The bus arguments for ``--fleet-roster``, ``--key-file`` and ``--insecure``.

    Raises:
        ConfigError: ``--insecure`` with a roster or a key; without it, either one missing; a
            file that does not load (see ``load_roster``, ``load_private_key``); a key that is
            not ``sysid``'s in the roster.
    """
    if insecure:
        if roster_file is not None or key_file is not None:
            raise ConfigError(
                "command line",
                "--insecure",
                "turns signing off: give no --fleet-roster or --key-file",
            )
        return {"insecure": True}
    if roster_file is None or key_file is None:
        missing = "--fleet-roster" if roster_file is None else "--key-file"
        raise ConfigError(
            "command line",
            missing,
            "peer messages are signed: give --fleet-roster and --key-file (or --insecure)",
        )
    auth: BusAuth = {"private_key": load_private_key(key_file), "roster": load_roster(roster_file)}
    try:
        check_bus_auth(sysid, auth["private_key"], auth["roster"], insecure=False)
    except ConfigError as exc:
        raise ConfigError(str(key_file), "", f"{exc.reason} ({roster_file})") from exc
    return auth


def key_file_name(sysid: int) -> str:
    """The private key file of ``sysid`` in a generated folder: ``uav<sysid>.key``."""
    return f"uav{sysid}.key"


def generate_fleet_keys(directory: str | Path, sysids: Iterable[int]) -> FleetKeyFiles:
    """Fresh keys for a fleet: ``roster.toml`` and ``uav<sysid>.key`` (0600) in ``directory``.

    Raises:
        ValueError: no sysid, or one out of 1..254.
        OSError: the folder cannot be written (or a key file already exists there).
    """
    wanted = sorted(set(sysids))
    if not wanted:
        raise ValueError("a fleet needs at least one sysid")
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    private = {sysid: Ed25519PrivateKey.generate() for sysid in wanted}
    roster = Roster.of_private(private)
    paths = {sysid: folder / key_file_name(sysid) for sysid in wanted}
    for sysid, key in private.items():
        write_private_key(paths[sysid], key)
    roster_path = folder / ROSTER_NAME
    write_roster(roster_path, roster)
    return FleetKeyFiles(roster_path, paths)


def public_key_hex(key: Ed25519PublicKey) -> str:
    """The raw 32-byte public key as 64 hex digits (the roster's format)."""
    raw = key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return raw.hex()


def write_roster(path: str | Path, roster: Roster) -> None:
    """Write ``roster`` as TOML (world-readable: public keys only)."""
    lines = ["# uavtrack fleet roster: each tracker's Ed25519 public key (hex), by sysid", "[keys]"]
    lines += [f'{sysid} = "{public_key_hex(roster[sysid])}"' for sysid in sorted(roster)]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_private_key(path: str | Path, key: Ed25519PrivateKey) -> None:
    """Write ``key`` as PKCS#8 PEM, created with mode 0600 (refuses to overwrite a file)."""
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as file:
        file.write(pem)


def load_roster(path: str | Path) -> Roster:
    """Read a roster file.

    Raises:
        ConfigError: unreadable, too big, not UTF-8 TOML, no ``[keys]`` table, a sysid that is not
            1..254, or a key that is not 64 hex digits of a valid Ed25519 public key.
    """
    source = str(path)
    text = _read_text(Path(path), MAX_ROSTER_BYTES)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", f"not valid TOML: {exc}") from exc
    table = data.get("keys")
    if not isinstance(table, dict) or not table:
        raise ConfigError(source, "keys", 'expected a [keys] table of sysid = "hex key" lines')
    keys: dict[int, Ed25519PublicKey] = {}
    for name, value in table.items():
        where = f"keys.{name}"
        if not _SYSID.match(name) or not 1 <= int(name) <= 254:
            raise ConfigError(source, where, "a sysid must be 1..254")
        if not isinstance(value, str) or not _HEX_KEY.match(value):
            raise ConfigError(
                source, where, "expected a 32-byte Ed25519 public key as 64 hex digits"
            )
        try:
            keys[int(name)] = Ed25519PublicKey.from_public_bytes(bytes.fromhex(value))
        except ValueError as exc:
            raise ConfigError(source, where, f"not an Ed25519 public key: {exc}") from exc
    return Roster(keys)


def load_private_key(path: str | Path) -> Ed25519PrivateKey:
    """Read one tracker's private key file.

    Raises:
        ConfigError: missing or unreadable, readable by group or others, not PEM, encrypted, or
            not an Ed25519 key.
    """
    file = Path(path)
    source = str(path)
    try:
        mode = file.stat().st_mode
    except OSError as exc:
        raise ConfigError(source, "", f"cannot read the key file: {exc.strerror}") from exc
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(
            source,
            "",
            f"the private key is accessible to other users (mode {stat.S_IMODE(mode):04o}); "
            "chmod 600 it",
        )
    data = _read_text(file, MAX_KEY_FILE_BYTES).encode("utf-8")
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except TypeError as exc:  # cryptography's word for "this one is encrypted"
        raise ConfigError(source, "", "the key is encrypted; provide an unencrypted key") from exc
    except (ValueError, UnsupportedAlgorithm) as exc:
        raise ConfigError(source, "", "not a PEM (PKCS#8) private key") from exc
    if not isinstance(key, Ed25519PrivateKey):
        raise ConfigError(source, "", f"expected an Ed25519 key, got {type(key).__name__}")
    return key


def _read_text(path: Path, limit: int) -> str:
    source = str(path)
    try:
        with path.open("rb") as file:
            data = file.read(limit + 1)
    except OSError as exc:
        raise ConfigError(source, "", f"cannot read the file: {exc.strerror}") from exc
    if len(data) > limit:
        raise ConfigError(source, "", f"larger than {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(source, "", f"not UTF-8 text (byte {exc.start})") from exc


def check_bus_auth(
    sysid: int, private_key: Ed25519PrivateKey | None, roster: Roster | None, insecure: bool
) -> None:
    """Check a bus's authentication settings (``PeerBusBase``'s arguments).

    Raises:
        ConfigError: neither key nor roster without ``insecure``, or either with it; a key that
            is not ``sysid``'s in the roster, or a ``sysid`` the roster has no key for.
    """
    if insecure:
        if private_key is not None or roster is not None:
            raise ConfigError(
                "bus", "insecure", "insecure turns signing off: give no key or roster"
            )
        return
    if private_key is None and roster is None:
        raise ConfigError(
            "bus",
            "auth",
            "an authenticated bus needs this tracker's private key and the fleet roster "
            "(or insecure=True, explicitly)",
        )
    if private_key is None or roster is None:
        return
    ours = roster.get(sysid)
    if ours is None:
        raise ConfigError("bus", "roster", f"sysid {sysid} has no key in the fleet roster")
    raw = serialization.Encoding.Raw, serialization.PublicFormat.Raw
    if private_key.public_key().public_bytes(*raw) != ours.public_bytes(*raw):
        raise ConfigError("bus", "key", f"the private key is not sysid {sysid}'s in the roster")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m companion.adapters.fleet_keys DIR SYSID [SYSID ...]``: provision a fleet.

    Writes ``DIR/roster.toml`` (give it to every tracker) and ``DIR/uav<S>.key`` per tracker
    (give each tracker only its own). Exit 2 on a usage error or an existing key file.
    """
    parser = argparse.ArgumentParser(
        prog="python -m companion.adapters.fleet_keys",
        description="Make a fleet's Ed25519 keys: a roster of public keys, a private key each.",
    )
    parser.add_argument("directory", type=Path, help="where to write roster.toml and uav<S>.key")
    parser.add_argument("sysids", type=int, nargs="+", help="the trackers' MAVLink sysids")
    args = parser.parse_args(argv)
    try:
        files = generate_fleet_keys(args.directory, args.sysids)
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"roster {files.roster}; keys " + " ".join(str(p) for p in files.keys.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
