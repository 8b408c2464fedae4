"""Verify the S/MIME signed documents of a DDS-Security keystore (``governance.p7s``,
``permissions.p7s``) with the ``cryptography`` package.

A ``.p7s`` file of SROS2 is a detached S/MIME message (RFC 8551, ``multipart/signed``): its first
part is the signed document as ``text/plain``, its second a base64 CMS / PKCS #7 SignedData
(RFC 5652) with one signer, the permissions CA. Fast DDS reads the document from the first part
and accepts it only if the signature verifies against its ``permissions_ca.cert.pem``.

``cryptography`` can write these (``pkcs7.PKCS7SignatureBuilder``) but has no public API to verify
them, so :func:`verify_smime` does what a verifier must: it takes the first part's bytes exactly
as signed, checks the signed attributes (content type ``data``, message digest = SHA-256 of those
bytes), and verifies the signer's ECDSA signature over the DER of the signed attributes with the
CA's public key, the signer being named by the CA's issuer and serial number. The little DER
reading it needs is here (definite lengths only: SignedData is DER).
"""
from __future__ import annotations

import base64
import hashlib
import re

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric import ec

# Object identifiers, DER-encoded (the value bytes of an OBJECT IDENTIFIER).
_OID_SIGNED_DATA = bytes.fromhex("2a864886f70d010702")      # 1.2.840.113549.1.7.2
_OID_DATA = bytes.fromhex("2a864886f70d010701")             # 1.2.840.113549.1.7.1
_OID_CONTENT_TYPE = bytes.fromhex("2a864886f70d010903")     # 1.2.840.113549.1.9.3
_OID_MESSAGE_DIGEST = bytes.fromhex("2a864886f70d010904")   # 1.2.840.113549.1.9.4
_OID_SHA256 = bytes.fromhex("608648016503040201")           # 2.16.840.1.101.3.4.2.1
_OID_ECDSA_SHA256 = bytes.fromhex("2a8648ce3d040302")       # 1.2.840.10045.4.3.2
_OID_EC_PUBLIC_KEY = bytes.fromhex("2a8648ce3d0201")        # 1.2.840.10045.2.1

_BOUNDARY = re.compile(rb'boundary="?([^";\r\n]+)"?', re.IGNORECASE)


class SignatureError(ValueError):
    """A signed document that does not verify; the message says which check failed."""


def verify_smime(p7s: bytes, ca_cert: x509.Certificate) -> bytes:
    """The document signed in ``p7s`` if its signature is a valid one by ``ca_cert``, else
    :class:`SignatureError`.

    Returns the document as signed, without the ``text/plain`` MIME header and with the CRLF line
    ends of S/MIME turned back into ``\\n``: for a keystore written by
    :mod:`disco_ros.security.keystore` that is byte for byte the ``.xml`` file beside it.
    """
    # Line ends as OpenSSL's S/MIME reader takes them (what Fast DDS uses): every line CRLF.
    p7s = p7s.replace(b"\r\n", b"\n").replace(b"\n", b"\r\n")
    signed, signature_der = _split_multipart(p7s)
    _verify_signed_data(signature_der, signed, ca_cert)
    header, sep, body = signed.partition(b"\r\n\r\n")
    if not sep or not re.match(rb"(?i)content-type:\s*text/plain", header):
        raise SignatureError("the signed part is not text/plain (signed without the Text option)")
    return body.replace(b"\r\n", b"\n")


# ------------------------------------------------------------------------------------------------
# MIME


def _split_multipart(p7s: bytes) -> tuple[bytes, bytes]:
    """(first part's bytes as signed, the signature's DER) of a multipart/signed message."""
    head, sep, body = p7s.partition(b"\r\n\r\n")
    if not sep:
        raise SignatureError("not an S/MIME message (no header block)")
    if not re.search(rb"(?i)content-type:\s*multipart/signed", head):
        raise SignatureError("not a detached S/MIME signature (Content-Type is not multipart/signed)")
    m = _BOUNDARY.search(head)
    if not m:
        raise SignatureError("multipart/signed without a boundary")
    delimiter = b"--" + m.group(1)
    # RFC 2046: a delimiter is CRLF "--" boundary; the CRLF belongs to the delimiter, not the part.
    pieces = (b"\r\n" + body).split(b"\r\n" + delimiter)
    if len(pieces) < 4 or not pieces[3].startswith(b"--"):
        raise SignatureError("multipart/signed does not hold exactly a document and a signature")
    signed = _after_line_end(pieces[1])
    sig_part = _after_line_end(pieces[2])
    sig_head, sep, sig_body = sig_part.partition(b"\r\n\r\n")
    if not sep or not re.search(rb"(?i)content-type:\s*application/(x-)?pkcs7-signature", sig_head):
        raise SignatureError("the second part is not an application/pkcs7-signature")
    if not re.search(rb"(?i)content-transfer-encoding:\s*base64", sig_head):
        raise SignatureError("the signature part is not base64")
    try:
        return signed, base64.b64decode(b"".join(sig_body.split()), validate=True)
    except ValueError as e:
        raise SignatureError(f"the signature part is not valid base64: {e}") from None


def _after_line_end(piece: bytes) -> bytes:
    """A part's bytes after the rest of its delimiter line (transport padding, CRLF)."""
    _, sep, rest = piece.partition(b"\r\n")
    if not sep:
        raise SignatureError("truncated multipart part")
    return rest


# ------------------------------------------------------------------------------------------------
# CMS SignedData


def _verify_signed_data(der: bytes, signed: bytes, ca_cert: x509.Certificate) -> None:
    content_info = _children(_one(der, 0x30, "ContentInfo"))
    if len(content_info) != 2 or content_info[0] != (0x06, _OID_SIGNED_DATA):
        raise SignatureError("the signature is not a CMS SignedData")
    tag, explicit = content_info[1]
    if tag != 0xA0:
        raise SignatureError("SignedData content missing")
    signed_data = _children(_one(explicit, 0x30, "SignedData"))
    if len(signed_data) < 4:
        raise SignatureError("SignedData too short")
    encap = _children(_expect(signed_data[2], 0x30, "EncapsulatedContentInfo"))
    if encap[0] != (0x06, _OID_DATA):
        raise SignatureError("the signed content type is not id-data")
    if len(encap) > 1:
        raise SignatureError("the signature is not detached (it carries its own content)")
    signer_infos = _children(_expect(signed_data[-1], 0x31, "SignerInfos"))
    if len(signer_infos) != 1:
        raise SignatureError(f"expected one signer, found {len(signer_infos)}")
    si = _children(_expect(signer_infos[0], 0x30, "SignerInfo"))
    if len(si) < 6:
        raise SignatureError("SignerInfo has no signed attributes")
    _check_signer_id(_expect(si[1], 0x30, "IssuerAndSerialNumber"), ca_cert)
    if _algorithm(si[2]) != _OID_SHA256:
        raise SignatureError("the digest algorithm is not SHA-256")
    tag, attrs_value = si[3]
    if tag != 0xA0:
        raise SignatureError("SignerInfo has no signed attributes")
    attrs = _attributes(attrs_value)
    if attrs.get(_OID_CONTENT_TYPE) != [(0x06, _OID_DATA)]:
        raise SignatureError("the contentType attribute is not id-data")
    digest = attrs.get(_OID_MESSAGE_DIGEST)
    if not digest or len(digest) != 1 or digest[0][0] != 0x04:
        raise SignatureError("no messageDigest attribute")
    if digest[0][1] != hashlib.sha256(signed).digest():
        raise SignatureError("the document does not match the signed digest (it was changed)")
    if _algorithm(si[4]) not in (_OID_ECDSA_SHA256, _OID_EC_PUBLIC_KEY):
        raise SignatureError("the signature algorithm is not ECDSA with SHA-256")
    signature = _expect(si[5], 0x04, "signature")
    key = ca_cert.public_key()
    if not isinstance(key, ec.EllipticCurvePublicKey):
        raise SignatureError("the CA key is not an elliptic-curve key")
    # RFC 5652 5.4: the signature is over the DER of the attributes as a SET OF (tag 0x31).
    try:
        key.verify(signature, _encode(0x31, attrs_value), ec.ECDSA(hashes.SHA256()))
    except InvalidSignature:
        raise SignatureError("the signature does not verify with the CA's public key") from None


def _check_signer_id(value: bytes, ca_cert: x509.Certificate) -> None:
    parts = _children(value)
    if len(parts) != 2 or parts[1][0] != 0x02:
        raise SignatureError("malformed IssuerAndSerialNumber")
    issuer = _encode(*parts[0])
    serial = int.from_bytes(parts[1][1], "big", signed=True)
    if issuer != ca_cert.issuer.public_bytes() or serial != ca_cert.serial_number:
        raise SignatureError("signed by another certificate than the CA's")


def _attributes(value: bytes) -> dict[bytes, list[tuple[int, bytes]]]:
    out: dict[bytes, list[tuple[int, bytes]]] = {}
    for tag, attr in _children(value):
        parts = _children(attr) if tag == 0x30 else []
        if len(parts) != 2 or parts[0][0] != 0x06 or parts[1][0] != 0x31:
            raise SignatureError("malformed signed attribute")
        if parts[0][1] in out:
            raise SignatureError("a signed attribute appears twice")
        out[parts[0][1]] = _children(parts[1][1])
    return out


def _algorithm(tlv: tuple[int, bytes]) -> bytes:
    parts = _children(_expect(tlv, 0x30, "AlgorithmIdentifier"))
    if not parts or parts[0][0] != 0x06:
        raise SignatureError("malformed AlgorithmIdentifier")
    return parts[0][1]


# ------------------------------------------------------------------------------------------------
# DER


def _read(buf: bytes, pos: int) -> tuple[int, bytes, int]:
    """(tag, value, position after it) of the TLV at ``pos`` (single-byte tags, definite lengths)."""
    if pos + 2 > len(buf):
        raise SignatureError("truncated DER")
    tag, length = buf[pos], buf[pos + 1]
    pos += 2
    if tag & 0x1F == 0x1F:
        raise SignatureError("unsupported DER tag")
    if length & 0x80:
        n = length & 0x7F
        if n == 0 or n > 4 or pos + n > len(buf):
            raise SignatureError("unsupported DER length")
        length = int.from_bytes(buf[pos:pos + n], "big")
        pos += n
    if pos + length > len(buf):
        raise SignatureError("truncated DER")
    return tag, buf[pos:pos + length], pos + length


def _children(value: bytes) -> list[tuple[int, bytes]]:
    out, pos = [], 0
    while pos < len(value):
        tag, v, pos = _read(value, pos)
        out.append((tag, v))
    return out


def _one(buf: bytes, tag: int, what: str) -> bytes:
    t, v, end = _read(buf, 0)
    if t != tag or end != len(buf):
        raise SignatureError(f"malformed {what}")
    return v


def _expect(tlv: tuple[int, bytes], tag: int, what: str) -> bytes:
    if tlv[0] != tag:
        raise SignatureError(f"malformed {what}")
    return tlv[1]


def _encode(tag: int, value: bytes) -> bytes:
    n = len(value)
    if n < 0x80:
        return bytes([tag, n]) + value
    size = n.to_bytes((n.bit_length() + 7) // 8, "big")
    return bytes([tag, 0x80 | len(size)]) + size + value
