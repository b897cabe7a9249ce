"""OPC UA security of ``serve-engine`` and ``monitor``: certificates, users, the security policy.

Rules (the same on the engine server and on the monitor's own server):

* Anonymous sessions may browse, read and subscribe; Write and Call need a user
  (:class:`DftwinUserManager`): a user name with the right password, or a client whose
  certificate (the X509 user token, or the application certificate of a signed channel) is
  one of the trusted certificates. A wrong password or an unknown user name is refused at
  session activation; an unknown certificate gets anonymous (read-only) rights.
* Endpoints: ``None`` (plain channel; a password is still sent encrypted with the server's
  certificate, asyncua's UserName token policy), ``Basic256Sha256`` ``Sign`` and
  ``SignAndEncrypt``.
* Certificates: given as files (``--certificate``, ``--private-key``), or a self-signed pair is
  made on first use (asyncua's ``setup_self_signed_certificate``, RSA 2048, SHA-256, valid
  365 days, regenerated when expired) in :func:`config_dir` ``/opcua``.
* Passwords never on the command line: the environment variable ``DFTWIN_OPCUA_PASSWORD`` or a
  file (``--password-file``, first line).
"""

from __future__ import annotations

import hmac
import os
import socket
from dataclasses import dataclass
from pathlib import Path

from ..errors import DftwinInputError

PASSWORD_ENV = "DFTWIN_OPCUA_PASSWORD"

#: The endpoint kinds a server may offer (``--security`` of serve-engine), in OPC UA terms.
ENDPOINTS = ("None", "Basic256Sha256,Sign", "Basic256Sha256,SignAndEncrypt")
#: Client security strings (``--security`` of monitor).
CLIENT_SECURITY = ("None", "Basic256Sha256,Sign", "Basic256Sha256,SignAndEncrypt")

_WRITE_REQUESTS = ("WriteRequest_Encoding_DefaultBinary", "CallRequest_Encoding_DefaultBinary")


def config_dir() -> Path:
    """Where dftwin keeps its generated certificates: ``$DFTWIN_CONFIG``, else
    ``$XDG_CONFIG_HOME/dftwin``, else ``~/.config/dftwin``."""
    if os.environ.get("DFTWIN_CONFIG"):
        return Path(os.environ["DFTWIN_CONFIG"])
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "dftwin"


def read_password(option: str, password_file: str | None) -> str:
    """The password of ``option`` from ``password_file`` (first line) or ``$DFTWIN_OPCUA_PASSWORD``.

    Raises
    ------
    DftwinInputError
        Neither given, the file unreadable or empty.
    """
    if password_file is not None:
        try:
            text = Path(password_file).read_text(encoding="utf-8")
        except OSError as exc:
            raise DftwinInputError(f"--password-file {password_file}: cannot read it ({exc.strerror})") from None
        pw = text.splitlines()[0].strip() if text.strip() else ""
        if not pw:
            raise DftwinInputError(f"--password-file {password_file}: empty (the password is its first line)")
        return pw
    pw = os.environ.get(PASSWORD_ENV, "")
    if not pw:
        raise DftwinInputError(f"{option}: set the password in the environment variable {PASSWORD_ENV} or --password-file FILE")
    return pw


def parse_client_security(text: str | None) -> tuple[str, str] | None:
    """``"Basic256Sha256,SignAndEncrypt"`` -> ``("Basic256Sha256", "SignAndEncrypt")``; None / "None" -> None."""
    if text is None or text.strip() == "None":
        return None
    parts = tuple(p.strip() for p in text.split(","))
    if ",".join(parts) not in CLIENT_SECURITY:
        raise DftwinInputError(f"--security {text!r}: allowed {', '.join(CLIENT_SECURITY)}")
    return parts  # type: ignore[return-value]


def parse_endpoints(text: str) -> tuple[str, ...]:
    """serve-engine ``--security``: endpoint kinds separated by ``;`` or ``+`` (e.g.
    ``"Basic256Sha256,SignAndEncrypt"``, ``"None+Basic256Sha256,Sign"``, ``"all"``)."""
    if text.strip() == "all":
        return ENDPOINTS
    kinds = tuple(k.strip() for k in text.replace("+", ";").split(";") if k.strip())
    bad = [k for k in kinds if k not in ENDPOINTS]
    if bad or not kinds:
        raise DftwinInputError(f"--security {text!r}: 'all' or endpoint kinds joined by '+' out of: {'; '.join(ENDPOINTS)}")
    return kinds


def policy_types(kinds) -> list:
    """asyncua ``SecurityPolicyType`` values of endpoint kinds."""
    from asyncua import ua

    table = {"None": ua.SecurityPolicyType.NoSecurity,
             "Basic256Sha256,Sign": ua.SecurityPolicyType.Basic256Sha256_Sign,
             "Basic256Sha256,SignAndEncrypt": ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt}
    return [table[k] for k in kinds]


@dataclass(frozen=True)
class CertificatePair:
    """An application instance certificate (DER or PEM file) and its private key (PEM file)."""

    certificate: Path
    private_key: Path


async def ensure_certificate(role: str, app_uri: str, certificate: str | Path | None = None,
                             private_key: str | Path | None = None) -> CertificatePair:
    """The certificate pair of ``role`` ("engine-server", "monitor-server", "client"): the files given, or a self-signed
    pair in ``config_dir()/opcua`` made (or renewed) on first use.

    Raises
    ------
    DftwinInputError
        Only one of the two files given, or a given file missing.
    """
    if (certificate is None) != (private_key is None):
        raise DftwinInputError("--certificate and --private-key go together (or neither: a self-signed pair is made)")
    if certificate is not None:
        for opt, p in (("--certificate", certificate), ("--private-key", private_key)):
            if not Path(p).is_file():
                raise DftwinInputError(f"{opt} {p}: no such file")
        return CertificatePair(Path(certificate), Path(private_key))
    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from cryptography.x509.oid import ExtendedKeyUsageOID

    d = config_dir() / "opcua"
    d.mkdir(parents=True, exist_ok=True)
    key, cert = d / f"{role}-key.pem", d / f"{role}-certificate.der"
    use = [ExtendedKeyUsageOID.SERVER_AUTH] if role.endswith("server") else [ExtendedKeyUsageOID.CLIENT_AUTH]
    await setup_self_signed_certificate(key, cert, app_uri, socket.gethostname(), use,
                                        {"organizationName": "dftwin", "organizationalUnitName": role})
    os.chmod(key, 0o600)
    return CertificatePair(cert, key)


def application_uri(role: str) -> str:
    """The OPC UA application URI of a dftwin server or client on this host."""
    return f"urn:dftwin:{role}:{socket.gethostname()}"


class DftwinUserManager:
    """asyncua user manager: anonymous read-only, password users and trusted certificates write.

    Parameters
    ----------
    users : dict[str, str]
        User name -> password.
    certificates : asyncua.server.user_managers.CertificateUserManager, optional
        The trusted client certificates (asyncua's own certificate user manager).
    """

    def __init__(self, users: dict[str, str], certificates=None) -> None:
        self.users = dict(users)
        self.certificates = certificates

    def get_user(self, iserver, username=None, password=None, certificate=None):
        from asyncua.crypto.permission_rules import User, UserRole

        if username:
            want = self.users.get(username)
            if isinstance(password, (bytes, bytearray)):
                password = bytes(password).decode("utf-8", "replace")
            if want is not None and password is not None and hmac.compare_digest(str(password).encode(), want.encode()):
                return User(role=UserRole.User, name=username)
            return None  # unknown user or wrong password: refused
        if certificate and self.certificates is not None:
            user = self.certificates.get_user(iserver, certificate=certificate)
            if user is not None:
                return user
        return User(role=UserRole.Anonymous)


async def user_manager(users: dict[str, str], trusted: list[str | Path] = ()) -> DftwinUserManager:
    """A :class:`DftwinUserManager` with the certificate files ``trusted`` as write users."""
    from asyncua.server.user_managers import CertificateUserManager

    certs = None
    if trusted:
        certs = CertificateUserManager()
        for p in trusted:
            if not Path(p).is_file():
                raise DftwinInputError(f"--trust-certificate {p}: no such file")
            await certs.add_user(Path(p), name=f"certificate:{Path(p).name}")
    return DftwinUserManager(users, certs)


def read_only_anonymous_ruleset():
    """asyncua permission ruleset: a User may do everything but administration; Anonymous
    everything a User may except Write and Call."""
    from asyncua import ua
    from asyncua.crypto.permission_rules import SimpleRoleRuleset, UserRole

    class _ReadOnlyAnonymous(SimpleRoleRuleset):
        def __init__(self):
            super().__init__()
            writes = {ua.NodeId(getattr(ua.ObjectIds, n)) for n in _WRITE_REQUESTS}
            self._permission_dict[UserRole.Anonymous] = set(self._permission_dict[UserRole.User]) - writes

    return _ReadOnlyAnonymous()


async def secure_server(server, *, name: str, role: str, endpoint: str, kinds, users: dict[str, str],
                        trusted=(), certificate=None, private_key=None) -> CertificatePair | None:
    """Configure an initialised asyncua ``Server``: endpoint, certificate, policies, users, rights.

    Returns the certificate pair in use (None when only the ``None`` endpoint is offered and no
    certificate was given; a password then still needs one, so one is made whenever users exist).
    """
    server.set_endpoint(endpoint)
    server.set_server_name(name)
    uri = application_uri(role)
    await server.set_application_uri(uri)
    pair = None
    if any(k != "None" for k in kinds) or users or certificate is not None:
        pair = await ensure_certificate(role, uri, certificate, private_key)
        await server.load_certificate(str(pair.certificate))
        await server.load_private_key(str(pair.private_key))
    server.set_security_policy(policy_types(kinds), permission_ruleset=read_only_anonymous_ruleset())
    server.iserver.user_manager = await user_manager(users, list(trusted))
    return pair


async def secure_client(client, *, security: tuple[str, str] | None, certificate=None, private_key=None,
                        server_certificate=None, user: str | None = None, password: str | None = None,
                        user_certificate=None, user_key=None) -> None:
    """Configure an asyncua ``Client`` before ``connect``: the secure channel and the identity.

    ``security`` None: a plain channel. Else (policy, mode): the client's application certificate
    (given or self-signed, made on first use) signs (and encrypts) the channel; the server's
    certificate is pinned when ``server_certificate`` is given, else taken from its endpoints.
    Identity: ``user`` + ``password``, or ``user_certificate`` + ``user_key`` (X509 token), or anonymous.
    """
    from asyncua.crypto import security_policies
    from asyncua import ua

    uri = application_uri("monitor")
    client.application_uri = uri
    if security is not None:
        pair = await ensure_certificate("client", uri, certificate, private_key)
        policy = getattr(security_policies, f"SecurityPolicy{security[0]}")
        await client.set_security(policy, str(pair.certificate), str(pair.private_key),
                                  server_certificate=None if server_certificate is None else str(server_certificate),
                                  mode=getattr(ua.MessageSecurityMode, security[1]))
    if user:
        client.set_user(user)
        client.set_password(password or "")
    elif user_certificate is not None:
        await client.load_client_certificate(str(user_certificate))
        await client.load_private_key(Path(user_key))
