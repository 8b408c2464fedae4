"""`disco security ...`: SROS2 keystore for the cell's enclaves, and whether Fast DDS can enforce it.

- ``disco security check``: does the Fast DDS that rclpy loads here have the DDS-Security plugins?
- ``disco security create-keystore``: `disco security create-keystore DIR`: an SROS2 keystore with an enclave per node of the cell.
"""
from __future__ import annotations

from disco_cli.command import Command


GROUP_HELP = "SROS2 keystore for the cell's enclaves, and whether Fast DDS can enforce it"


HELP_CHECK = "say whether the installed Fast DDS has the DDS-Security plugins (exit 0) or not (exit 1)"


def add_check_arguments(p) -> None:
    pass


HELP_CREATE_KEYSTORE = "create or update an SROS2 keystore for the cell's enclaves"


def add_create_keystore_arguments(p) -> None:
    from disco_ros.security.keystore import DEFAULT_DAYS

    p.add_argument("dir", help="keystore directory (created if missing); ROS_SECURITY_KEYSTORE")
    p.add_argument("--cell", action="append", default=[], metavar="CELL",
                   help="cell description whose nodes get enclaves (repeatable; default: every "
                        "cell in config/cells)")
    p.add_argument("--enclave", action="append", default=[], metavar="PATH",
                   help="an extra enclave, e.g. /disco/operator (repeatable)")
    p.add_argument("--domain-id", action="append", type=int, default=[], metavar="N",
                   help="DDS domain the governance and permissions cover (repeatable; default: "
                        "$ROS_DOMAIN_ID, else 0)")
    p.add_argument("--days", type=int, default=DEFAULT_DAYS,
                   help=f"validity of a new CA and of new enclave certificates (default {DEFAULT_DAYS})")
    p.add_argument("--force", action="store_true",
                   help="new CA and new keys for every enclave, even where the old ones are valid")


def security_check(args) -> int:
    from disco_ros.security.probe import probe_fast_dds

    result = probe_fast_dds()
    print(result.describe())
    if result.available:
        print("SROS2 works here: see docs/security.md to enable it")
        return 0
    print("SROS2 cannot be enabled here: a node started with ROS_SECURITY_ENABLE=true and its "
          "enclave fails at creation; docs/security.md says what protects the cell instead")
    return 1


def security_create_keystore(args) -> int:
    import os
    import shlex
    import sys

    from disco_ros.cell import CellError
    from disco_ros.security.keystore import KeystoreError, cell_enclaves, create_keystore

    try:
        domains = args.domain_id or [int(os.environ.get("ROS_DOMAIN_ID") or 0)]
        enclaves = cell_enclaves(args.cell or None) + list(args.enclave)
        report = create_keystore(args.dir, enclaves, domain_ids=domains, days=args.days,
                                 force=args.force)
    except (CellError, KeystoreError, ValueError) as e:
        print(f"disco security create-keystore: error: {e}", file=sys.stderr)
        return 2
    print(f"keystore {report.root}: CA {'created' if report.ca_created else 'kept'}, "
          f"domain(s) {', '.join(map(str, sorted(set(domains))))}, "
          f"{len(report.written)} file(s) written")
    for label, names in (("new", report.created), ("kept", report.kept),
                         ("also in the keystore, left as they are", report.others)):
        if names:
            print(f"  enclaves {label}: {' '.join(names)}")
    root = shlex.quote(str(report.root))
    print(f"use it: export ROS_SECURITY_KEYSTORE={root} ROS_SECURITY_ENABLE=true "
          f"ROS_SECURITY_STRATEGY=Enforce   (needs a Fast DDS with security: disco security check)")
    return 0


COMMANDS = (
    Command("check", HELP_CHECK, add_check_arguments, security_check),
    Command("create-keystore", HELP_CREATE_KEYSTORE, add_create_keystore_arguments, security_create_keystore),
)
