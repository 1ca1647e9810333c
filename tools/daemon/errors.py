"""The configuration's error type, apart from the TOML mapping (:mod:`.tomlmap`, which imports msgspec) so that
the commands can catch it without importing that at ``--help``."""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration mistake: ``where`` is ``file:line`` (or the file alone), ``key`` the dotted key path.

    One error may hold several (:meth:`of`): ``errors`` lists them, and the text is one line per mistake.
    """

    def __init__(self, message: str, *, key: str = "", where: str = "") -> None:
        self.key = key
        self.where = where
        self.detail = message
        self.errors: list[ConfigError] = [self]
        prefix = f"{where}: " if where else ""
        keypart = f"{key}: " if key else ""
        super().__init__(f"{prefix}{keypart}{message}")

    @classmethod
    def of(cls, errors: list[ConfigError]) -> ConfigError:
        """One error for all of ``errors`` (by line in the file), or the only one."""
        flat = [e for err in errors for e in err.errors]
        if len(flat) == 1:
            return flat[0]

        def line(e: ConfigError) -> int:
            tail = e.where.rpartition(":")[2]
            return int(tail) if tail.isdigit() else 0

        flat.sort(key=line)
        first = flat[0]
        combined = cls(first.detail, key=first.key, where=first.where)
        combined.errors = flat
        combined.args = ("\n".join(str(e) for e in flat),)
        return combined
