"""SROS2 for the cell (docs/security.md): the keystore `disco security create-keystore` writes, the
launchers' enclaves, `disco security check`, and what a node does with security on.

Verified here on the PyPI Fast DDS (no security plugins): the keystore's layout, certificates
(checked with `cryptography` and OpenSSL), key modes and signatures (checked with the OpenSSL CLI,
as Fast DDS reads them with OpenSSL; without the CLI those tests skip), the enclave set, the launcher's `--enclave` per node
and its early failure, and the exact refusal of a node started with security enforced. The
enforcement itself (a participant without the cell's certificates sees and reaches nothing) needs
a Fast DDS built with security, so that test is skipped here and runs on a ROS 2 workstation.
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import load_pem_private_key
from cryptography.x509.oid import NameOID

from disco_ros.cell import CellError, launch_node_kwargs, load_cell
from disco_ros.launcher import Launcher, node_command
from disco_ros.security.keystore import cell_enclaves, create_keystore, keystore_enclaves
from disco_ros.security.probe import (FastDDSSecurity, fast_dds_has_security,
                                      security_preflight)

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
CELLS = ("sim", "real")
# What sros2's create_keystore + create_enclave leave in a keystore (Jazzy).
PUBLIC = ("ca.cert.pem", "identity_ca.cert.pem", "permissions_ca.cert.pem")
PRIVATE = ("ca.key.pem", "identity_ca.key.pem", "permissions_ca.key.pem")
ENCLAVE = ("cert.pem", "key.pem", "identity_ca.cert.pem", "permissions_ca.cert.pem",
           "governance.p7s", "permissions.xml", "permissions.p7s")
NO_SECURITY_LIBS = "This Fast DDS version doesn't have the security libraries"
HAS_SECURITY = fast_dds_has_security()
EXTRA = "/disco/operator"
OPENSSL = shutil.which("openssl")


def _described_enclaves() -> set[str]:
    return {f"/disco/{n.name}" for c in CELLS for n in load_cell(c, check_files=False).nodes}


@pytest.fixture(scope="module")
def keystore(tmp_path_factory) -> Path:
    """One keystore made by the CLI, for the cell's nodes and an operator (read-only tests)."""
    root = tmp_path_factory.mktemp("ks") / "keystore"
    assert _disco("security", "create-keystore", str(root), "--enclave", EXTRA).returncode == 0
    return root


def _disco(*args: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "disco_ros", *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=timeout)


def _make(root: Path, enclaves, **kw) -> Path:
    create_keystore(root, enclaves, **kw)
    return root


def _cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def _ca(root: Path, role: str) -> x509.Certificate:
    return _cert(root / "public" / f"{role}.cert.pem")


def _signed(root: Path) -> list[Path]:
    """governance.xml and every permissions.xml of a keystore."""
    return [root / "enclaves" / "governance.xml", *sorted((root / "enclaves").glob("**/permissions.xml"))]


def _text(el, path: str) -> list[str]:
    return [e.text for e in el.findall(path)]


def _openssl(*args: str, stdin: bytes = b"") -> subprocess.CompletedProcess:
    """The openssl CLI's answer (bytes); the test skips where the CLI is not installed."""
    if OPENSSL is None:
        pytest.skip("no openssl CLI: the signatures are verified with OpenSSL, as Fast DDS does "
                    "(make installs the apt package openssl)")
    return subprocess.run([OPENSSL, *args], input=stdin, capture_output=True, timeout=30)


def _smime_verify(p7s: bytes, root: Path) -> subprocess.CompletedProcess:
    """``p7s`` checked as Fast DDS checks it (SMIME_read_PKCS7 + PKCS7_verify, text mode) with the
    permissions CA of keystore ``root`` as the only trust. OpenSSL prints the document even when
    the check fails: only the exit status says it verified."""
    return _openssl("smime", "-verify", "-text", "-CAfile", str(root / "public/permissions_ca.cert.pem"),
                    "-no-CApath", "-no-CAstore", stdin=p7s)


def _signed_document(p7s: Path, root: Path) -> bytes:
    """The document ``p7s`` signs, if it verifies against ``root``'s permissions CA."""
    r = _smime_verify(p7s.read_bytes(), root)
    assert r.returncode == 0, (p7s, r.stderr.decode())
    return r.stdout.replace(b"\r\n", b"\n")


def _refused(p7s: bytes, root: Path, why: bytes) -> None:
    """OpenSSL refuses ``p7s`` against ``root``'s permissions CA, for the reason ``why``."""
    r = _smime_verify(p7s, root)
    assert r.returncode != 0 and why in r.stderr, r.stderr.decode()


# ------------------------------------------------------------------------------------------------
# the keystore


def test_keystore_has_the_sros2_layout(keystore):
    for name in PUBLIC:
        assert (keystore / "public" / name).is_file(), name
    for name in PRIVATE:
        assert (keystore / "private" / name).is_file(), name
    for name in ("governance.xml", "governance.p7s"):
        assert (keystore / "enclaves" / name).is_file(), name
    # one CA in both roles, as sros2 makes it
    ca = (keystore / "public" / "ca.cert.pem").read_bytes()
    assert all((keystore / "public" / n).read_bytes() == ca for n in PUBLIC)
    assert keystore_enclaves(keystore) == sorted(_described_enclaves() | {EXTRA})
    for enclave in keystore_enclaves(keystore):
        d = keystore / "enclaves" / enclave.lstrip("/")
        assert sorted(p.name for p in d.iterdir() if p.is_file()) == sorted(ENCLAVE), enclave
        assert (d / "identity_ca.cert.pem").read_bytes() == ca
        assert (d / "permissions_ca.cert.pem").read_bytes() == ca
        assert (d / "governance.p7s").resolve() == (keystore / "enclaves" / "governance.p7s").resolve()


def test_enclave_certificates_chain_to_the_identity_ca_and_name_the_enclave(keystore):
    ca = _ca(keystore, "identity_ca")
    ca.verify_directly_issued_by(ca)                       # self-signed
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert isinstance(ca.public_key().curve, ec.SECP256R1)
    for enclave in keystore_enclaves(keystore):
        d = keystore / "enclaves" / enclave.lstrip("/")
        cert = _cert(d / "cert.pem")
        cert.verify_directly_issued_by(ca)                  # raises InvalidSignature otherwise
        assert [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)] == [enclave]
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        assert isinstance(cert.public_key().curve, ec.SECP256R1)
        assert cert.not_valid_after_utc <= ca.not_valid_after_utc
        # key.pem is this certificate's key: what it signs, the certificate's key verifies
        key = load_pem_private_key((d / "key.pem").read_bytes(), None)
        cert.public_key().verify(key.sign(b"probe", ec.ECDSA(hashes.SHA256())), b"probe",
                                 ec.ECDSA(hashes.SHA256()))
    # and a certificate from another keystore (a CA of the same name, another key) does not
    stranger = _make(keystore.parent / "stranger", ["/disco/capture"])
    with pytest.raises(InvalidSignature):
        _cert(stranger / "enclaves/disco/capture/cert.pem").verify_directly_issued_by(ca)


def test_private_keys_are_readable_by_the_owner_only(keystore):
    keys = [keystore / "private" / n for n in PRIVATE]
    keys += [keystore / "enclaves" / e.lstrip("/") / "key.pem" for e in keystore_enclaves(keystore)]
    for k in keys:
        assert stat.S_IMODE(k.stat().st_mode) == 0o600, k
    assert stat.S_IMODE((keystore / "private").stat().st_mode) == 0o700


def test_governance_and_permissions_are_signed_by_the_permissions_ca_over_exactly_the_xml(keystore):
    """Fast DDS reads the .p7s with OpenSSL; the CLI does the same, so it must accept every file
    and give back exactly the XML beside it."""
    for xml in _signed(keystore):
        assert _signed_document(xml.with_suffix(".p7s"), keystore) == xml.read_bytes(), xml


def test_openssl_verifies_the_enclave_certificates(keystore):
    for e in keystore_enclaves(keystore):
        r = _openssl("verify", "-CAfile", str(keystore / "public/identity_ca.cert.pem"),
                     str(keystore / "enclaves" / e.lstrip("/") / "cert.pem"))
        assert r.returncode == 0 and r.stdout.strip().endswith(b": OK"), r.stdout + r.stderr


def test_a_tampered_document_fails_verification(keystore, tmp_path):
    gov = (keystore / "enclaves" / "governance.p7s").read_bytes()
    perm = (keystore / "enclaves/disco/capture/permissions.p7s").read_bytes()
    _signed_document(keystore / "enclaves/disco/capture/permissions.p7s", keystore)   # untouched: fine
    # the document inside the signed file changed: weaker protection, a wider grant
    for p7s, old, new in ((gov, b"<rtps_protection_kind>ENCRYPT", b"<rtps_protection_kind>NONE"),
                          (perm, b"<default>DENY", b"<default>ALLOW"),
                          (perm, b"CN=/disco/capture", b"CN=/disco/capturf")):
        assert old in p7s
        _refused(p7s.replace(old, new), keystore, b"digest failure")
    # the signature changed (its last byte, the end of the ECDSA value): the digest still matches
    head, sep, tail = perm.rpartition(b'filename="smime.p7s"\r\n\r\n')
    b64, sep2, end = tail.partition(b"\r\n\r\n")
    der = bytearray(base64.b64decode(b"".join(b64.split())))
    der[-1] ^= 0x01
    flipped = head + sep + base64.encodebytes(bytes(der)).replace(b"\n", b"\r\n") + sep2[2:] + end
    _refused(flipped, keystore, b"signature failure")
    assert b"digest failure" not in _smime_verify(flipped, keystore).stderr
    # signed by someone else's CA (a CA of the same name, another key)
    other = _make(tmp_path / "other", [])
    _refused(gov, other, b"certificate verify error")
    _refused((other / "enclaves/governance.p7s").read_bytes(), keystore, b"certificate verify error")
    # the .xml beside it edited: it is no longer the signed document (Fast DDS reads the .p7s),
    # and a re-run of the generator puts back the document and a valid signature
    root = _make(tmp_path / "ks", ["/disco/capture"])
    xml = root / "enclaves/disco/capture/permissions.xml"
    good = xml.read_bytes()
    xml.write_bytes(good.replace(b"<default>DENY", b"<default>ALLOW"))
    assert _signed_document(xml.with_suffix(".p7s"), root) != xml.read_bytes()
    report = create_keystore(root, ["/disco/capture"])
    assert xml in report.written and xml.read_bytes() == good
    assert _signed_document(xml.with_suffix(".p7s"), root) == good
    # a re-run also re-signs a .p7s whose signed text was changed, or that another CA signed (the
    # same governance, from the other keystore), though the .xml beside it is right
    gov_xml, gov_p7s = root / "enclaves/governance.xml", root / "enclaves/governance.p7s"
    assert gov_xml.read_bytes() == (other / "enclaves/governance.xml").read_bytes()
    for bad in (gov_p7s.read_bytes().replace(b"ENCRYPT", b"NONE", 1),
                (other / "enclaves/governance.p7s").read_bytes()):
        gov_p7s.write_bytes(bad)
        assert create_keystore(root, ["/disco/capture"]).written == (gov_xml, gov_p7s)
        assert _signed_document(gov_p7s, root) == gov_xml.read_bytes()


def test_governance_protects_and_permissions_grant_each_certificate_its_subject(keystore, ros_domain):
    """The CLI's default domain is the cell's: $ROS_DOMAIN_ID (this module's)."""
    gov = ET.parse(keystore / "enclaves" / "governance.xml").getroot()
    rule = gov.find("domain_access_rules/domain_rule")
    assert _text(rule, "domains/id") == [str(ros_domain)]
    assert rule.findtext("allow_unauthenticated_participants") == "false"
    assert rule.findtext("enable_join_access_control") == "true"
    for kind in ("discovery", "liveliness", "rtps"):
        assert rule.findtext(f"{kind}_protection_kind") == "ENCRYPT", kind
    (topic,) = rule.findall("topic_access_rules/topic_rule")
    assert topic.findtext("topic_expression") == "*"
    for flag in ("discovery_protection", "liveliness_protection", "read_access_control",
                 "write_access_control"):
        assert topic.findtext(f"enable_{flag}") == "true", flag
    assert topic.findtext("metadata_protection_kind") == topic.findtext("data_protection_kind") == "ENCRYPT"

    for enclave in keystore_enclaves(keystore):
        d = keystore / "enclaves" / enclave.lstrip("/")
        cert = _cert(d / "cert.pem")
        (grant,) = ET.parse(d / "permissions.xml").getroot().findall("permissions/grant")
        assert grant.get("name") == enclave
        assert grant.findtext("subject_name") == cert.subject.rfc4514_string() == f"CN={enclave}"
        assert grant.findtext("validity/not_before") == cert.not_valid_before_utc.isoformat()
        assert grant.findtext("validity/not_after") == cert.not_valid_after_utc.isoformat()
        assert grant.findtext("default") == "DENY"
        rules = grant.findall("allow_rule")
        assert rules and not grant.findall("deny_rule")
        topics = set()
        for r in rules:
            assert _text(r, "domains/id") == [str(ros_domain)]
            pub, sub = set(_text(r, "publish/topics/topic")), set(_text(r, "subscribe/topics/topic"))
            assert pub == sub
            topics |= pub
        assert topics == {"rt/*", "rq/*", "rr/*", "ros_discovery_info"}


def test_domain_ids_are_configurable(tmp_path):
    root = tmp_path / "ks"
    r = _disco("security", "create-keystore", str(root), "--cell", "real", "--domain-id", "7",
               "--domain-id", "3")
    assert r.returncode == 0, r.stderr
    assert _text(ET.parse(root / "enclaves/governance.xml").getroot(), ".//domains/id") == ["3", "7"]
    perm = ET.parse(root / "enclaves/disco/capture/permissions.xml").getroot()
    assert set(_text(perm, ".//allow_rule/domains/id")) == {"3", "7"}
    assert _disco("security", "create-keystore", str(tmp_path / "x"), "--domain-id", "999").returncode == 2


def test_the_enclaves_are_the_cell_descriptions_nodes(tmp_path, monkeypatch):
    described = _described_enclaves()
    assert described == {"/disco/sim_bridge", "/disco/capture", "/disco/keyframe_reasoner",
                         "/disco/grasp_sampler", "/disco/executor", "/disco/orchestrator", "/disco/console"}
    assert cell_enclaves() == sorted(described)
    assert cell_enclaves(["real"]) == sorted(described - {"/disco/sim_bridge"})
    # a node added to a description gets its enclave; a namespace is part of it
    cell = tmp_path / "mine.yaml"
    cell.write_text("nodes:\n  - {name: capture, executable: capture}\n"
                    "  - {name: capture, executable: capture, namespace: /left}\n")
    assert cell_enclaves([str(cell)]) == ["/disco/capture", "/disco/left/capture"]
    r = _disco("security", "create-keystore", str(tmp_path / "ks"), "--cell", str(cell))
    assert r.returncode == 0, r.stderr
    assert keystore_enclaves(tmp_path / "ks") == ["/disco/capture", "/disco/left/capture"]
    assert _disco("security", "create-keystore", str(tmp_path / "ks2"), "--enclave", "op").returncode == 2


def test_rerunning_keeps_the_ca_and_the_enclaves_unless_forced(tmp_path):
    root = tmp_path / "ks"
    first = create_keystore(root, ["/disco/capture", "/disco/executor"])
    assert first.ca_created and set(first.created) == {"/disco/capture", "/disco/executor"}
    ca, key = (root / "public/ca.cert.pem").read_bytes(), (root / "private/ca.key.pem").read_bytes()
    enclave_key = (root / "enclaves/disco/capture/key.pem").read_bytes()
    again = create_keystore(root, ["/disco/capture", "/disco/executor", EXTRA])
    assert not again.ca_created and again.created == (EXTRA,)
    assert set(again.kept) == {"/disco/capture", "/disco/executor"}
    assert (root / "public/ca.cert.pem").read_bytes() == ca
    assert (root / "private/ca.key.pem").read_bytes() == key
    assert (root / "enclaves/disco/capture/key.pem").read_bytes() == enclave_key
    assert all(p.parent.name == "operator" for p in again.written)       # nothing else touched
    assert create_keystore(root, ["/disco/capture"]).written == ()
    assert create_keystore(root, ["/disco/capture"]).others == ("/disco/executor", EXTRA)

    forced = create_keystore(root, ["/disco/capture", "/disco/executor", EXTRA], force=True)
    assert forced.ca_created and len(forced.created) == 3
    new_ca = _ca(root, "identity_ca")
    assert (root / "public/ca.cert.pem").read_bytes() != ca
    for e in ("capture", "executor", "operator"):
        _cert(root / "enclaves/disco" / e / "cert.pem").verify_directly_issued_by(new_ca)
    # an enclave whose certificate is not the CA's is reissued on the next run
    stranger = _make(tmp_path / "stranger", ["/disco/capture"])
    shutil.copy(stranger / "enclaves/disco/capture/cert.pem", root / "enclaves/disco/capture/cert.pem")
    assert create_keystore(root, ["/disco/capture"]).created == ("/disco/capture",)
    _cert(root / "enclaves/disco/capture/cert.pem").verify_directly_issued_by(new_ca)
    # every signed file is the new CA's (last: this needs the openssl CLI)
    for xml in _signed(root):
        assert _signed_document(xml.with_suffix(".p7s"), root) == xml.read_bytes()


# ------------------------------------------------------------------------------------------------
# the launchers


def _secure_env(monkeypatch, keystore: Path, strategy: str = "Enforce") -> None:
    monkeypatch.setenv("ROS_SECURITY_KEYSTORE", str(keystore))
    monkeypatch.setenv("ROS_SECURITY_ENABLE", "true")
    monkeypatch.setenv("ROS_SECURITY_STRATEGY", strategy)


def test_the_launchers_give_each_node_its_enclave_when_security_is_on(keystore, monkeypatch):
    cell = load_cell("sim", check_files=False)
    for var in ("ROS_SECURITY_KEYSTORE", "ROS_SECURITY_ENABLE", "ROS_SECURITY_STRATEGY"):
        monkeypatch.delenv(var, raising=False)
    for n in cell.nodes:
        assert "--enclave" not in node_command(n)
        assert "ros_arguments" not in launch_node_kwargs(n)
    monkeypatch.setenv("ROS_SECURITY_ENABLE", "false")
    monkeypatch.setenv("ROS_SECURITY_KEYSTORE", str(keystore))
    assert all("--enclave" not in node_command(n) for n in cell.nodes)
    _secure_env(monkeypatch, keystore)
    for n in cell.nodes:
        cmd = node_command(n)
        i = cmd.index("--enclave")
        assert cmd[i + 1] == f"/disco/{n.name}" and cmd.index("--ros-args") < i
        assert launch_node_kwargs(n)["ros_arguments"] == ["--enclave", f"/disco/{n.name}"]
    r = _disco("up", "sim", "--dry-run", env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    for n in cell.nodes:
        assert f"--enclave /disco/{n.name}" in r.stdout


def _probe(available: bool):
    return lambda: FastDDSSecurity(library=Path("/lib/libfastrtps.so"),
                                   found=("builtin.PKI-DH",) if available else (),
                                   missing=() if available else ("builtin.PKI-DH",))


def test_the_launcher_preflight_says_why_a_secured_cell_would_not_start(keystore, tmp_path):
    cell = ["/disco/capture", "/disco/orchestrator"]
    env = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_KEYSTORE": str(keystore),
           "ROS_SECURITY_STRATEGY": "Enforce"}
    never = lambda: pytest.fail("probed Fast DDS without need")  # noqa: E731
    assert security_preflight(cell, {}, never) is None
    assert security_preflight(cell, dict(env, ROS_SECURITY_ENABLE="1"), never) is None
    assert security_preflight(cell, env, _probe(True)) is None
    assert "no DDS-Security plugins" in security_preflight(cell, env, _probe(False))
    missing = security_preflight(cell + ["/disco/nobody"], env, _probe(True))
    assert "/disco/nobody" in missing and "create-keystore" in missing
    no_ks = dict(env, ROS_SECURITY_KEYSTORE=str(tmp_path / "none"))
    assert "not a directory" in security_preflight(cell, no_ks, never)
    # Permissive: rcl runs a node without its enclave unprotected, so only the plugins matter
    permissive = dict(env, ROS_SECURITY_STRATEGY="Permissive")
    assert security_preflight(["/disco/nobody"], permissive, never) is None
    assert security_preflight(cell, dict(no_ks, ROS_SECURITY_STRATEGY="Permissive"), never) is None
    assert "no DDS-Security plugins" in security_preflight(cell, permissive, _probe(False))
    broken = _make(tmp_path / "ks", ["/disco/capture"])
    (broken / "enclaves/disco/capture/permissions.p7s").unlink()
    assert "/disco/capture" in security_preflight(["/disco/capture"],
                                                  dict(env, ROS_SECURITY_KEYSTORE=str(broken)),
                                                  _probe(True))


@pytest.mark.skipif(HAS_SECURITY, reason="this Fast DDS has the security plugins")
def test_disco_up_fails_early_with_one_line_without_the_security_plugins(keystore, monkeypatch):
    _secure_env(monkeypatch, keystore)
    with pytest.raises(CellError, match="no DDS-Security plugins"):
        Launcher(load_cell("sim", check_files=False))
    r = _disco("up", "sim", "--no-color", env=dict(os.environ), timeout=120)
    assert r.returncode == 2
    assert r.stdout == "" and len(r.stderr.strip().splitlines()) == 1, r.stdout + r.stderr
    assert r.stderr.startswith("disco up: error: ROS_SECURITY_ENABLE=true") and "libfast" in r.stderr


# ------------------------------------------------------------------------------------------------
# this install's Fast DDS


_NODE = ("import rclpy, sys\n"
         "rclpy.init(args=['--ros-args', '--enclave', sys.argv[1]])\n"
         "from rclpy.node import Node\n"
         "n = Node('security_probe')\n"
         "print('maps:', *sorted({l.split()[-1] for l in open('/proc/self/maps') if 'libfast' in l}))\n"
         "print('NODE STARTED')\n")


def _start_node(enclave: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-c", _NODE, enclave], capture_output=True, text=True,
                          env=env, timeout=120, cwd=ROOT)


@pytest.fixture(scope="module")
def enforced_node(keystore):
    """A node started with security enforced and the keystore's /disco/capture enclave."""
    env = dict(os.environ, ROS_SECURITY_KEYSTORE=str(keystore), ROS_SECURITY_ENABLE="true",
               ROS_SECURITY_STRATEGY="Enforce")
    return _start_node("/disco/capture", env)


def test_security_check_tells_the_truth_about_this_fast_dds(enforced_node):
    # the library a plain node maps, and whether the plugins' names are in it
    plain = _start_node("/", {k: v for k, v in os.environ.items() if not k.startswith("ROS_SECURITY")})
    assert "NODE STARTED" in plain.stdout, plain.stderr
    libs = [p for p in plain.stdout.split("maps:")[1].split() if "/libfastrtps.so" in p or "/libfastdds.so" in p]
    assert len(libs) == 1, plain.stdout
    data = Path(libs[0]).read_bytes()
    # each plugin: its registered name, or the RTTI name of the class that implements it
    in_library = all(any(m in data for m in markers) for markers in (
        (b"builtin.PKI-DH", b"security5PKIDHE"),
        (b"builtin.Access-Permissions", b"security11PermissionsE"),
        (b"builtin.AES-GCM-GMAC", b"security10AESGCMGMACE")))
    # what a node with security on really does
    refused = NO_SECURITY_LIBS in enforced_node.stderr
    assert refused != ("NODE STARTED" in enforced_node.stdout), enforced_node.stdout + enforced_node.stderr
    r = _disco("security", "check")
    assert r.returncode == (0 if in_library else 1), r.stdout + r.stderr
    assert r.returncode == (1 if refused else 0), r.stdout + r.stderr
    assert str(Path(libs[0])) in r.stdout
    assert ("has no DDS-Security plugins" in r.stdout) == (r.returncode == 1)
    assert fast_dds_has_security() == (r.returncode == 0)


@pytest.mark.skipif(HAS_SECURITY, reason="this Fast DDS has the security plugins")
def test_a_node_with_security_enforced_refuses_to_start_on_this_fast_dds(enforced_node, keystore):
    """The right failure (docs/security.md): no node runs unprotected when security is asked for.
    rcl found the enclave of our keystore and handed it to Fast DDS, which has no plugins."""
    assert enforced_node.returncode != 0 and "NODE STARTED" not in enforced_node.stdout
    assert f"Found security directory: {keystore}/enclaves/disco/capture" in enforced_node.stderr
    assert NO_SECURITY_LIBS in enforced_node.stderr
    assert "Please compile Fast DDS using the -DSECURITY=ON CMake option" in enforced_node.stderr
    # an enclave the keystore lacks is refused by rcl itself, before Fast DDS
    env = dict(os.environ, ROS_SECURITY_KEYSTORE=str(keystore), ROS_SECURITY_ENABLE="true",
               ROS_SECURITY_STRATEGY="Enforce")
    r = _start_node("/disco/nobody", env)
    assert r.returncode != 0 and "NODE STARTED" not in r.stdout
    assert "SECURITY ERROR" in r.stderr and "enclaves/disco/nobody' does not exist" in r.stderr


# ------------------------------------------------------------------------------------------------
# enforcement (a Fast DDS with the security plugins only)


_CLIENT = r"""
import json, sys, time
from rclpy.action import ActionClient
from rclpy.node import Node
from disco_ros import runtime as rt

wait = float(sys.argv[1])
rt.init(args=sys.argv[2:])
node = Node("security_client")
rt.background_spin(node)
Trigger = rt.get_interface("std_srvs/srv/Trigger")
LG = rt.get_interface("disco_msgs/srv/LanguageGrasp")
FJT = rt.get_interface("control_msgs/action/FollowJointTrajectory")
lg = node.create_client(LG, "/disco/language_grasp")
stop = node.create_client(Trigger, "/disco/stop")
arm = ActionClient(node, FJT, "/panda_arm_controller/follow_joint_trajectory")
out = {"language_grasp": lg.wait_for_service(timeout_sec=wait)}
out["controller"] = arm.wait_for_server(timeout_sec=5.0 if out["language_grasp"] else 1.0)
out["stop"] = stop.wait_for_service(timeout_sec=1.0)

def answered(future, timeout):
    t0 = time.monotonic()
    while not future.done() and time.monotonic() - t0 < timeout:
        time.sleep(0.05)
    return future.done() and future.result() is not None

# a call is sent even where no server was seen: it must not get through either
out["language_grasp_answered"] = answered(
    lg.call_async(LG.Request(instruction="grasp the mug", execute=False)), 90.0 if out["language_grasp"] else 5.0)
out["controller_answered"] = answered(arm.send_goal_async(FJT.Goal()), 30.0 if out["controller"] else 5.0)
# topics someone else publishes (our own clients make the action's feedback/status topics), nodes
mine = node.get_name()
out["topics"] = sorted(t for t, _ in node.get_topic_names_and_types()
                       if any(i.node_name != mine for i in node.get_publishers_info_by_topic(t)))
out["nodes"] = sorted(n for n in node.get_node_names() if n != mine)
print("RESULT " + json.dumps(out), flush=True)
"""


def _client(env: dict, wait: float, enclave: str | None) -> dict:
    args = ["--ros-args", "--enclave", enclave] if enclave else []
    r = subprocess.run([PY, "-c", _CLIENT, str(wait), *args], capture_output=True, text=True,
                       env=env, timeout=wait + 240, cwd=ROOT)
    lines = [line for line in r.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, r.stdout[-2000:] + r.stderr[-3000:]
    return json.loads(lines[-1][len("RESULT "):])


@pytest.mark.slow
@pytest.mark.skipif(not HAS_SECURITY, reason="this Fast DDS has no DDS-Security plugins (the PyPI "
                    "wheel); runs where Fast DDS is built with -DSECURITY=ON (ROS 2 Debian packages)")
def test_only_a_participant_with_the_cells_certificates_reaches_the_cell(tmp_path, ros_domain):
    """With security enforced, `disco up` starts each node in its enclave; a client with the
    cell's certificates sees the cell's topics and can call the language goal and the
    controller; one without security, and one certified by another CA, see and reach nothing."""
    keystore = _make(tmp_path / "keystore", cell_enclaves() + [EXTRA], domain_ids=[ros_domain])
    stranger = _make(tmp_path / "stranger", [EXTRA], domain_ids=[ros_domain])
    base = {k: v for k, v in os.environ.items() if not k.startswith("ROS_SECURITY")}
    secure = dict(base, ROS_SECURITY_KEYSTORE=str(keystore), ROS_SECURITY_ENABLE="true",
                  ROS_SECURITY_STRATEGY="Enforce")
    log = open(tmp_path / "up.log", "wb")
    up = subprocess.Popen([PY, "-m", "disco_ros", "up", "sim", "--only", "sim_bridge,orchestrator",
                           "--no-color"], stdout=log, stderr=subprocess.STDOUT, env=secure, cwd=ROOT,
                          start_new_session=True)
    try:
        friend = _client(secure, 240.0, EXTRA)
        text = (tmp_path / "up.log").read_text(errors="replace")
        for node in ("sim_bridge", "orchestrator"):
            assert f"Found security directory: {keystore}/enclaves/disco/{node}" in text, text[-3000:]
        assert friend["language_grasp"] and friend["language_grasp_answered"], (friend, text[-3000:])
        assert friend["controller"] and friend["controller_answered"], friend
        assert friend["stop"]
        assert {"/disco/status", "/joint_states", "/clock"} <= set(friend["topics"]), friend["topics"]
        assert {"sim_bridge", "orchestrator"} <= set(friend["nodes"]), friend["nodes"]
        for who, env, enclave in (("no security", base, None),
                                  ("another CA", dict(secure, ROS_SECURITY_KEYSTORE=str(stranger)), EXTRA)):
            seen = _client(env, 20.0, enclave)
            assert not any(seen[k] for k in ("language_grasp", "language_grasp_answered", "controller",
                                             "controller_answered", "stop")), (who, seen)
            assert seen["topics"] == [] and seen["nodes"] == [], (who, seen)
    finally:
        os.killpg(up.pid, signal.SIGINT)
        try:
            up.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait()
        log.close()
