"""``alphanav check-config PATH``: validate a configuration file the way ``alphanav run`` does, and exit.

Every table is mapped onto its dataclass (unknown keys, wrong types, missing values), the combinations are
checked (sources, inputs the estimator mode needs, time bases, names, links), each CAN source's DBC is loaded and
its signal map bound, each MAVLink decoder built (signing keys read) and the Zenoh configuration file resolved;
no bus, link or session is opened. Prints ``PATH: ok`` and a one-line summary per source (exit status 0), or
every mistake of the file (each table is checked on its own, so one mistake does not hide others), one a line as
``FILE:LINE: KEY: what is wrong`` (exit status 2). Zenoh settings that a Zenoh configuration
file sets differently are listed as warnings.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import ConfigError


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``alphanav check-config``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("\n\n", 1)[1] if __doc__ else None
    parser.add_argument("path", type=Path, help="the configuration file (TOML)")
    parser.add_argument("--quiet", "-q", action="store_true", help="print nothing when the file is valid")


def run(args: argparse.Namespace) -> int:
    """Check the file; 0 when valid, 2 with the message otherwise."""
    from .config import load_config, sources  # here, not at the top: --help answers without the drivers

    try:
        loaded = load_config(args.path)
    except ConfigError as exc:
        if len(exc.errors) == 1:
            print(f"alphanav check-config: {exc}", file=sys.stderr)
        else:
            print(f"alphanav check-config: {len(exc.errors)} mistakes:", file=sys.stderr)
            for err in exc.errors:
                print(f"  {err}", file=sys.stderr)
        return 2
    if args.quiet:
        return 0
    cfg = loaded.config
    print(f"{args.path}: ok ({loaded.digest})")
    for info in sources(cfg):
        print(f"  {info.key:<12} {info.name:<16} {', '.join(sorted(info.kinds)):<58} {info.time_base} clock")
    print(f"  estimator    {cfg.estimator.mode.value}, GPS aiding {'on' if cfg.estimator.use_gps else 'off'}")
    from alphanav.estimator.kernel import load, unsupported

    try:
        ks = load(cfg.estimator.kernel, unsupported(cfg.estimator))[1]
        print(f"  epochs on    {'the compiled kernel' if ks.backend == 'c' else f'the numpy reference ({ks.reason})'}")
    except (RuntimeError, ValueError) as exc:  # kernel = c without a kernel, or a bad ALPHANAV_KERNEL
        print(f"alphanav check-config: {exc}", file=sys.stderr)
        return 2
    if cfg.pipeline.publish:
        from alphanav.bridge.session import resolve_config

        resolved = resolve_config(cfg.zenoh)
        keys = cfg.output.keys
        print(f"  zenoh        {resolved.mode}, states on {keys.state}")
        for conflict in resolved.conflicts:
            print(f"  warning: Zenoh configuration conflict: {conflict}")
    else:
        print("  zenoh        off (pipeline.publish = false)")
    ros = cfg.ros2
    if ros.enabled:
        topics = ", ".join(f"{ros.topic_name(t)} {t.rate_hz:g} Hz" for t in ros.topics)
        node = f"{ros.namespace.rstrip('/')}/{ros.node}"
        print(f"  ros2         domain {ros.domain_id}, {ros.distro}, node {node}: {topics}")
    out = cfg.mavlink_out
    if out.enabled:
        print(f"  mavlink_out  ODOMETRY {out.rate_hz:g} Hz to {out.autopilot} on {out.link.url}")
    return 0
