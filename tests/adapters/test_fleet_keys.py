"""Fleet key files: generated per run, loaded with errors that name the file and what is wrong."""

from __future__ import annotations

import os
import stat
from collections.abc import Callable
from pathlib import Path

import pytest
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ec import SECP256R1, generate_private_key

from companion.adapters.fleet_keys import (
    generate_fleet_keys,
    load_bus_auth,
    load_private_key,
    load_roster,
    public_key_hex,
)
from companion.errors import ConfigError
from companion.protocol.peer_auth import sign, verify


def test_generated_keys_load_back_and_sign_for_their_tracker(tmp_path: Path) -> None:
    files = generate_fleet_keys(tmp_path / "keys", [4, 2, 3, 3])
    assert sorted(files.keys) == [2, 3, 4]
    roster = load_roster(files.roster)
    assert sorted(roster) == [2, 3, 4]
    for sysid, path in files.keys.items():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        key = load_private_key(path)
        assert public_key_hex(key.public_key()) == public_key_hex(roster[sysid])
    topic = "uavtrack/m/uav/2/state"
    assert verify(roster, topic, sign(load_private_key(files.keys[2]), topic, b'{"a":1}')).ok
    assert not verify(roster, topic, sign(load_private_key(files.keys[3]), topic, b'{"a":1}')).ok


def test_generation_never_overwrites_a_key(tmp_path: Path) -> None:
    generate_fleet_keys(tmp_path, [2])
    with pytest.raises(FileExistsError):
        generate_fleet_keys(tmp_path, [2])


def _hex(n: int) -> str:
    return "ab" * n


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        pytest.param("keys = [", "", "not valid TOML", id="bad-toml"),
        pytest.param("[fleet]\n", "keys", r"\[keys\] table", id="no-keys-table"),
        pytest.param(f'[keys]\n0 = "{_hex(32)}"\n', "keys.0", "1..254", id="sysid-0"),
        pytest.param(f'[keys]\nuav2 = "{_hex(32)}"\n', "keys.uav2", "1..254", id="sysid-name"),
        pytest.param(f'[keys]\n2 = "{_hex(31)}"\n', "keys.2", "64 hex digits", id="short-key"),
        pytest.param("[keys]\n2 = 7\n", "keys.2", "64 hex digits", id="not-a-string"),
    ],
)
def test_a_bad_roster_names_file_key_and_reason(
    tmp_path: Path, text: str, key: str, reason: str
) -> None:
    path = tmp_path / "roster.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=reason) as caught:
        load_roster(path)
    assert (caught.value.source, caught.value.key) == (str(path), key)


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        pytest.param(b"\xff\xfe", "not UTF-8", id="binary"),
        pytest.param(b"x" * 100_000, "larger than", id="huge"),
    ],
)
def test_a_roster_that_is_no_text_is_refused(tmp_path: Path, content: bytes, reason: str) -> None:
    path = tmp_path / "roster.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=reason):
        load_roster(path)


def _ec_key() -> bytes:
    return generate_private_key(SECP256R1()).private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def _encrypted_ed25519(tmp_path: Path) -> bytes:
    files = generate_fleet_keys(tmp_path / "enc", [2])
    key = load_private_key(files.keys[2])
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.BestAvailableEncryption(b"pw"),
    )


@pytest.mark.parametrize(
    ("make", "mode", "reason"),
    [
        pytest.param(lambda _: b"-----BEGIN nonsense", 0o600, "not a PEM", id="not-pem"),
        pytest.param(lambda _: _ec_key(), 0o600, "expected an Ed25519 key", id="ec-key"),
        pytest.param(_encrypted_ed25519, 0o600, "encrypted", id="encrypted"),
        pytest.param(lambda _: _ec_key(), 0o644, r"other users \(mode 0644\); chmod 600", id="world-readable"),
    ],
)  # fmt: skip
def test_a_bad_private_key_file_says_what_is_wrong(
    tmp_path: Path, make: Callable[[Path], bytes], mode: int, reason: str
) -> None:
    path = tmp_path / "uav2.key"
    path.write_bytes(make(tmp_path))
    os.chmod(path, mode)
    with pytest.raises(ConfigError, match=reason) as caught:
        load_private_key(path)
    assert caught.value.source == str(path)


def test_a_missing_key_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read") as caught:
        load_private_key(tmp_path / "nope.key")
    assert caught.value.source == str(tmp_path / "nope.key")


def test_bus_auth_from_the_command_line_loads_and_matches(tmp_path: Path) -> None:
    files = generate_fleet_keys(tmp_path, [2, 3])
    auth = load_bus_auth(2, files.roster, files.keys[2], insecure=False)
    assert sorted(auth["roster"]) == [2, 3]
    assert public_key_hex(auth["private_key"].public_key()) == public_key_hex(auth["roster"][2])
    assert load_bus_auth(2, None, None, insecure=True) == {"insecure": True}
    with pytest.raises(ConfigError, match=r"not sysid 2's in the roster") as caught:
        load_bus_auth(2, files.roster, files.keys[3], insecure=False)
    assert caught.value.source == str(files.keys[3])


@pytest.mark.parametrize(
    ("roster", "key", "insecure", "flag"),
    [
        pytest.param(True, False, False, "--key-file", id="no-key"),
        pytest.param(False, True, False, "--fleet-roster", id="no-roster"),
        pytest.param(False, False, False, "--fleet-roster", id="neither"),
        pytest.param(True, True, True, "--insecure", id="insecure-with-keys"),
    ],
)
def test_bus_auth_flags_must_agree(
    tmp_path: Path, roster: bool, key: bool, insecure: bool, flag: str
) -> None:
    files = generate_fleet_keys(tmp_path, [2])
    with pytest.raises(ConfigError) as caught:
        load_bus_auth(2, files.roster if roster else None, files.keys[2] if key else None, insecure)
    assert caught.value.key == flag
