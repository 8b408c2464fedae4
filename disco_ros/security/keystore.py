"""Write an SROS2 keystore for the cell's enclaves, with the ``cryptography`` package.

The layout is that of ``ros2 security create_keystore`` + ``create_enclave`` (sros2, Jazzy), so
rcl, rmw_fastrtps and the sros2 tools read it as their own::

    DIR/public/ca.cert.pem                 the keystore's CA (ECDSA prime256v1, self-signed)
    DIR/public/identity_ca.cert.pem        -> ca.cert.pem   authenticates participants
    DIR/public/permissions_ca.cert.pem     -> ca.cert.pem   signs governance and permissions
    DIR/private/ca.key.pem                 its key (mode 0600; private/ is 0700)
    DIR/private/identity_ca.key.pem        -> ca.key.pem
    DIR/private/permissions_ca.key.pem     -> ca.key.pem
    DIR/enclaves/governance.xml            the domain's rules (OMG DDS-Security 1.1 governance)
    DIR/enclaves/governance.p7s            the same, S/MIME-signed by the permissions CA
    DIR/enclaves/<enclave>/cert.pem        the enclave's identity: CN=<enclave>, issued by the CA
    DIR/enclaves/<enclave>/key.pem         its key (mode 0600)
    DIR/enclaves/<enclave>/permissions.xml one grant for CN=<enclave> (DDS-Security permissions)
    DIR/enclaves/<enclave>/permissions.p7s the same, signed
    DIR/enclaves/<enclave>/{identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s}
                                           -> the keystore's (relative symlinks, as sros2)

Governance: participants must authenticate (``allow_unauthenticated_participants`` false) and be
granted the domain (``enable_join_access_control``); discovery, liveliness and every RTPS message
are encrypted; every topic (``*``) has read/write access control and encrypted data and metadata.
Permissions: each enclave may publish and subscribe every ROS topic, service and action
(``rt/*``, ``rq/*``, ``rr/*``) and ``ros_discovery_info`` on the keystore's domains, for its
certificate's validity; anything else is denied. That is sros2's default grant: a cell node may
talk to the cell, a participant without the cell's certificates can't talk to it at all.

The enclaves come from the cell descriptions (:func:`cell_enclaves`: ``/disco/<node>`` for every
node of ``config/cells/*.yaml``), plus any extra clients asked for (an operator's tools).

Re-running keeps what is valid: the CA, each enclave's key and certificate (while they chain to
the CA and name the enclave), and any signed file that holds this run's document signed by this
CA (:func:`_sign_if_changed`); ``force`` makes a new CA and reissues everything.

Nothing here verifies a signature: ``cryptography`` writes S/MIME but has no API to verify it, and
a hand-written CMS verifier is not worth keeping. Verification is OpenSSL's, as Fast DDS does it
(``openssl smime -verify -text -CAfile public/permissions_ca.cert.pem``; test/test_security.py).
"""
from __future__ import annotations

import datetime as dt
import email
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import pkcs7
from cryptography.x509.oid import NameOID

from disco_ros.security import check_enclave_name, enclave_for

DEFAULT_DAYS = 3650           # sros2's validity for the CA and each enclave certificate
CA_COMMON_NAME = "disco_ros keystore CA"

PUBLIC, PRIVATE, ENCLAVES = "public", "private", "enclaves"
CA_CERT, CA_KEY = "ca.cert.pem", "ca.key.pem"
CA_ROLES = ("identity_ca", "permissions_ca")     # both are the one CA, as with sros2
GOVERNANCE = "governance"
ENCLAVE_FILES = ("cert.pem", "key.pem", "identity_ca.cert.pem", "permissions_ca.cert.pem",
                 "governance.p7s", "permissions.xml", "permissions.p7s")

_XSI = "http://www.w3.org/2001/XMLSchema-instance"
_GOVERNANCE_XSD = "http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd"
_PERMISSIONS_XSD = "http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd"
# What a ROS 2 participant uses: topics (rt/), service and action requests (rq/) and replies (rr/).
ROS_TOPIC_PATTERNS = ("rq/*", "rr/*", "rt/*")


class KeystoreError(ValueError):
    """A keystore that can't be written as asked; the message says what to do."""


@dataclass(frozen=True)
class KeystoreReport:
    """What :func:`create_keystore` did."""

    root: Path
    ca_created: bool
    created: tuple[str, ...] = ()        # enclaves given a new key and certificate
    kept: tuple[str, ...] = ()           # enclaves whose key and certificate were kept
    others: tuple[str, ...] = ()         # enclaves already in the keystore, not asked for (left)
    written: tuple[Path, ...] = ()       # files (re)written


# ------------------------------------------------------------------------------------------------
# which enclaves


def cell_enclaves(cells: Iterable[str] | None = None) -> list[str]:
    """The enclaves of the cells' nodes, sorted: ``/disco/<node>`` for every node of each named
    cell description (default: every one in ``config/cells``), read by :mod:`disco_ros.cell`,
    the source of truth for which nodes a cell has."""
    from disco_ros.cell import cell_dirs, load_cell

    if cells is None:
        names: set[str] = set()
        for d in cell_dirs():
            if d.is_dir():
                names |= {p.stem for p in d.glob("*.yaml")}
        cells = sorted(names)
    out: set[str] = set()
    for c in cells:
        out |= {enclave_for(n) for n in load_cell(c, check_files=False).nodes}
    return sorted(out)


def enclave_dir(root: str | os.PathLike, enclave: str) -> Path:
    """Where rcl looks for an enclave: ``<keystore>/enclaves/<enclave path>``."""
    return Path(root) / ENCLAVES / check_enclave_name(enclave).lstrip("/")


def keystore_enclaves(root: str | os.PathLike) -> list[str]:
    """The enclaves a keystore holds (directories with a ``key.pem``), sorted."""
    base = Path(root) / ENCLAVES
    return sorted("/" + p.parent.relative_to(base).as_posix() for p in base.glob("**/key.pem"))


# ------------------------------------------------------------------------------------------------
# documents (pure)


def governance_xml(domain_ids: Sequence[int] = (0,)) -> bytes:
    """The governance document (OMG DDS-Security 1.1, the element order of its XSD)."""
    dds = ET.Element("dds", {"xmlns:xsi": _XSI, "xsi:noNamespaceSchemaLocation": _GOVERNANCE_XSD})
    rule = ET.SubElement(ET.SubElement(dds, "domain_access_rules"), "domain_rule")
    rule.append(_domains(domain_ids))
    _leaves(rule, [("allow_unauthenticated_participants", "false"),
                   ("enable_join_access_control", "true"),
                   ("discovery_protection_kind", "ENCRYPT"),
                   ("liveliness_protection_kind", "ENCRYPT"),
                   ("rtps_protection_kind", "ENCRYPT")])
    topic = ET.SubElement(ET.SubElement(rule, "topic_access_rules"), "topic_rule")
    _leaves(topic, [("topic_expression", "*"),
                    ("enable_discovery_protection", "true"),
                    ("enable_liveliness_protection", "true"),
                    ("enable_read_access_control", "true"),
                    ("enable_write_access_control", "true"),
                    ("metadata_protection_kind", "ENCRYPT"),
                    ("data_protection_kind", "ENCRYPT")])
    return _document(dds)


def permissions_xml(enclave: str, not_before: dt.datetime, not_after: dt.datetime,
                    domain_ids: Sequence[int] = (0,)) -> bytes:
    """The permissions document of one enclave: one grant for the subject ``CN=<enclave>``,
    valid from ``not_before`` to ``not_after`` (UTC), allowing every ROS topic, service and
    action and ``ros_discovery_info`` on ``domain_ids``, denying anything else."""
    check_enclave_name(enclave)
    dds = ET.Element("dds", {"xmlns:xsi": _XSI, "xsi:noNamespaceSchemaLocation": _PERMISSIONS_XSD})
    grant = ET.SubElement(ET.SubElement(dds, "permissions"), "grant", {"name": enclave})
    ET.SubElement(grant, "subject_name").text = subject_name(enclave)
    validity = ET.SubElement(grant, "validity")
    _leaves(validity, [("not_before", _utc(not_before)), ("not_after", _utc(not_after))])
    for topics in (ROS_TOPIC_PATTERNS, ("ros_discovery_info",)):
        allow = ET.SubElement(grant, "allow_rule")
        allow.append(_domains(domain_ids))
        for kind in ("publish", "subscribe"):
            names = ET.SubElement(ET.SubElement(allow, kind), "topics")
            for t in topics:
                ET.SubElement(names, "topic").text = t
    ET.SubElement(grant, "default").text = "DENY"
    return _document(dds)


def subject_name(enclave: str) -> str:
    """The subject of an enclave's certificate as the permissions name it: ``CN=<enclave>``."""
    return f"CN={enclave}"


def sign_smime(document: bytes, cert: x509.Certificate, key: ec.EllipticCurvePrivateKey) -> bytes:
    """``document`` as SROS2 signs it: detached S/MIME (``multipart/signed``), ``text/plain``
    (the Text option: CRLF line ends, a MIME header inside the signed bytes, which Fast DDS
    strips when it reads the file), SHA-256, signer ``cert``."""
    return (pkcs7.PKCS7SignatureBuilder().set_data(document)
            .add_signer(cert, key, hashes.SHA256())
            .sign(serialization.Encoding.SMIME,
                  [pkcs7.PKCS7Options.Text, pkcs7.PKCS7Options.DetachedSignature]))


def issue_ca(now: dt.datetime, days: int = DEFAULT_DAYS,
             common_name: str = CA_COMMON_NAME) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A new self-signed CA: prime256v1 key (DDS-Security 9.3.1), ``BasicConstraints`` CA."""
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])
    cert = (_cert_builder(name, name, key.public_key(), now, now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=1), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, key_cert_sign=True, crl_sign=True,
                                         encipher_only=False, decipher_only=False), critical=True)
            .sign(key, hashes.SHA256()))
    return key, cert


def issue_enclave(enclave: str, ca_key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate,
                  now: dt.datetime, days: int = DEFAULT_DAYS
                  ) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A new key and certificate for ``enclave``: subject ``CN=<enclave>``, issued by the CA,
    valid ``days`` from ``now`` but never past the CA's own end."""
    check_enclave_name(enclave)
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, enclave)])
    end = min(now + dt.timedelta(days=days), ca_cert.not_valid_after_utc)
    cert = (_cert_builder(name, ca_cert.subject, key.public_key(), now, end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=False)
            .sign(ca_key, hashes.SHA256()))
    return key, cert


# ------------------------------------------------------------------------------------------------
# the keystore on disk


def create_keystore(root: str | os.PathLike, enclaves: Iterable[str], *,
                    domain_ids: Sequence[int] = (0,), days: int = DEFAULT_DAYS,
                    force: bool = False, now: dt.datetime | None = None) -> KeystoreReport:
    """Create or update the keystore at ``root`` for ``enclaves`` (see the module docstring).

    ``domain_ids``: the DDS domains the governance and permissions cover (``ROS_DOMAIN_ID`` of
    the cell). ``days``: validity of a new CA and of each new enclave certificate. ``force``:
    a new CA and new keys for every enclave, even where the old ones are valid.
    """
    root = Path(root).expanduser().resolve()
    enclaves = sorted({check_enclave_name(e) for e in enclaves})
    domain_ids = _check_domains(domain_ids)
    if days < 1:
        raise KeystoreError(f"days must be at least 1, got {days}")
    now = (now or dt.datetime.now(dt.timezone.utc)).replace(microsecond=0)
    written: list[Path] = []

    for sub, mode in ((PUBLIC, 0o755), (PRIVATE, 0o700), (ENCLAVES, 0o755)):
        (root / sub).mkdir(parents=True, exist_ok=True)
        os.chmod(root / sub, mode)
    ca_key, ca_cert, ca_created = _load_or_create_ca(root, now, days, force, written)
    for role in CA_ROLES:
        _symlink(root / PUBLIC / f"{role}.cert.pem", CA_CERT)
        _symlink(root / PRIVATE / f"{role}.key.pem", CA_KEY)
    _sign_if_changed(root / ENCLAVES / f"{GOVERNANCE}.xml", governance_xml(domain_ids),
                     ca_cert, ca_key, written)

    created, kept = [], []
    for enclave in enclaves:
        d = enclave_dir(root, enclave)
        d.mkdir(parents=True, exist_ok=True)
        cert = None if force else _valid_enclave_cert(d, enclave, ca_cert, now)
        if cert is None:
            key, cert = issue_enclave(enclave, ca_key, ca_cert, now, days)
            _write(d / "key.pem", _key_pem(key), 0o600, written)
            _write(d / "cert.pem", cert.public_bytes(serialization.Encoding.PEM), 0o644, written)
            created.append(enclave)
        else:
            os.chmod(d / "key.pem", 0o600)
            kept.append(enclave)
        for role in CA_ROLES:
            _symlink(d / f"{role}.cert.pem", os.path.relpath(root / PUBLIC / f"{role}.cert.pem", d))
        _symlink(d / f"{GOVERNANCE}.p7s", os.path.relpath(root / ENCLAVES / f"{GOVERNANCE}.p7s", d))
        doc = permissions_xml(enclave, cert.not_valid_before_utc, cert.not_valid_after_utc, domain_ids)
        _sign_if_changed(d / "permissions.xml", doc, ca_cert, ca_key, written)
    others = tuple(e for e in keystore_enclaves(root) if e not in enclaves)
    return KeystoreReport(root=root, ca_created=ca_created, created=tuple(created),
                          kept=tuple(kept), others=others, written=tuple(written))


def load_ca(root: str | os.PathLike) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """The keystore's CA key and certificate (``KeystoreError`` if missing or not a pair)."""
    root = Path(root)
    cert_path, key_path = root / PUBLIC / CA_CERT, root / PRIVATE / CA_KEY
    if not cert_path.is_file() or not key_path.is_file():
        raise KeystoreError(f"{root} has no CA ({cert_path.name} / {key_path.name} missing)")
    cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
    key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey) or key.public_key() != cert.public_key():
        raise KeystoreError(f"{key_path} is not the key of {cert_path}")
    return key, cert


def _load_or_create_ca(root: Path, now: dt.datetime, days: int, force: bool,
                       written: list[Path]) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate, bool]:
    have = (root / PUBLIC / CA_CERT).is_file() and (root / PRIVATE / CA_KEY).is_file()
    if have and not force:
        key, cert = load_ca(root)
        os.chmod(root / PRIVATE / CA_KEY, 0o600)
        if cert.not_valid_after_utc <= now:
            raise KeystoreError(f"the CA of {root} expired on {cert.not_valid_after_utc:%Y-%m-%d}: "
                                f"make a new one with --force (every enclave is reissued)")
        return key, cert, False
    key, cert = issue_ca(now, days)
    _write(root / PRIVATE / CA_KEY, _key_pem(key), 0o600, written)
    _write(root / PUBLIC / CA_CERT, cert.public_bytes(serialization.Encoding.PEM), 0o644, written)
    return key, cert, True


def _valid_enclave_cert(d: Path, enclave: str, ca_cert: x509.Certificate,
                        now: dt.datetime) -> x509.Certificate | None:
    """The enclave's certificate if it and its key can be kept, else None."""
    try:
        cert = x509.load_pem_x509_certificate((d / "cert.pem").read_bytes())
        key = serialization.load_pem_private_key((d / "key.pem").read_bytes(), password=None)
        cert.verify_directly_issued_by(ca_cert)
    except (OSError, ValueError, TypeError, InvalidSignature):
        return None
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    if ([a.value for a in names] != [enclave] or key.public_key() != cert.public_key()
            or cert.not_valid_after_utc <= now):
        return None
    return cert


def _sign_if_changed(xml_path: Path, document: bytes, ca_cert: x509.Certificate,
                     ca_key: ec.EllipticCurvePrivateKey, written: list[Path]) -> None:
    """Write ``document`` and its signature (``.p7s`` beside it) unless both are there already:
    the ``.xml`` is ``document`` and the ``.p7s`` is signed by this CA over it
    (:func:`_holds_signed`); otherwise (an edited file, another CA, after ``--force``) re-sign.

    The kept ``.p7s`` is not verified (that needs a CMS verifier, see the module docstring), and
    need not be: only this writer signs with the CA's key, and a file with this document and this
    signer is what re-signing would write again (but for the random ECDSA nonce). What that leaves
    out is a ``.p7s`` damaged only in its signature bytes: it is kept, and Fast DDS refuses it when
    a node starts; delete it and re-run to re-sign."""
    p7s = xml_path.with_suffix(".p7s")
    try:
        if xml_path.read_bytes() == document and _holds_signed(p7s.read_bytes(), document, ca_cert):
            return
    except OSError:
        pass
    _write(xml_path, document, 0o644, written)
    _write(p7s, sign_smime(document, ca_cert, ca_key), 0o644, written)


def _holds_signed(p7s: bytes, document: bytes, ca_cert: x509.Certificate) -> bool:
    """True if ``p7s`` is a detached S/MIME message (read with :mod:`email`) whose signed text
    part is ``document`` as :func:`sign_smime` signs it (CRLF line ends) and whose PKCS #7
    signature carries ``ca_cert`` and no other certificate (the signer's, which
    ``PKCS7SignatureBuilder`` embeds)."""
    message = email.message_from_bytes(p7s)
    parts = message.get_payload() if message.get_content_type() == "multipart/signed" else None
    if not isinstance(parts, list) or len(parts) != 2:
        return False
    text, signature = parts
    if (text.get_content_type() != "text/plain"
            or text.get_payload(decode=True) != document.replace(b"\n", b"\r\n")):
        return False
    try:
        certificates = pkcs7.load_der_pkcs7_certificates(signature.get_payload(decode=True) or b"")
    except ValueError:
        return False
    return certificates == [ca_cert]


# ------------------------------------------------------------------------------------------------
# helpers


def _cert_builder(subject: x509.Name, issuer: x509.Name, public_key, start: dt.datetime,
                  end: dt.datetime) -> x509.CertificateBuilder:
    return (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer)
            .public_key(public_key).serial_number(x509.random_serial_number())
            .not_valid_before(start).not_valid_after(end))


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _write(path: Path, data: bytes, mode: int, written: list[Path]) -> None:
    """Write atomically (a temporary file in the same directory, then rename), with ``mode``
    from the start, so a key is never readable by others, not even while it is written."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    written.append(path)


def _symlink(link: Path, target: str) -> None:
    if link.is_symlink() and os.readlink(link) == str(target):
        return
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(target)


def _check_domains(domain_ids: Sequence[int]) -> tuple[int, ...]:
    ids = tuple(sorted(set(int(d) for d in domain_ids)))
    if not ids or any(not 0 <= d <= 232 for d in ids):
        raise KeystoreError(f"domain ids must be 0..232 (Fast DDS' range), got {list(domain_ids)}")
    return ids


def _domains(domain_ids: Sequence[int]) -> ET.Element:
    el = ET.Element("domains")
    for d in domain_ids:
        ET.SubElement(el, "id").text = str(d)
    return el


def _leaves(parent: ET.Element, items: list[tuple[str, str]]) -> None:
    for tag, text in items:
        ET.SubElement(parent, tag).text = text


def _utc(t: dt.datetime) -> str:
    """``2026-01-31T12:00:00+00:00``, the xs:dateTime form sros2 writes."""
    if t.tzinfo is None:
        t = t.replace(tzinfo=dt.timezone.utc)
    return t.astimezone(dt.timezone.utc).replace(microsecond=0).isoformat()


def _document(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"
