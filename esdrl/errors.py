"""Errors a user fixes from their message alone (a config key, a file): the CLI prints them as one line, without a
traceback; ``HYDRA_FULL_ERROR=1`` shows the traceback."""

from __future__ import annotations

from typing import Any

_UNSET = object()


class UserError(Exception):
    """Raised for a bad config value or key, or a missing or damaged file, with a message that names it."""


class ConfigError(UserError, ValueError):
    """A config value (or key) that no run could honour.

    Structured, as every check raises it: ``owner`` (the class or schema that checked the value), ``field`` (its
    name there), ``value``, ``allowed`` (what would be accepted) and, once known, ``key`` (its dotted config key:
    :func:`esdrl.config.validate` fills it in from the node the object was built from, :meth:`at`). The message is
    made from them: ``"<key>=<value> is invalid; allowed: <allowed>"``, or ``"<owner>: <field>=..."`` before the key
    is known. A check across several keys, whose words do not fit that form, gives ``message`` alone.
    """

    def __init__(
        self,
        message: str | None = None,
        *,
        owner: str | None = None,
        field: str | None = None,
        value: Any = _UNSET,
        allowed: str | None = None,
        key: str | None = None,
    ):
        self.owner, self.field, self.allowed, self.key = owner, field, allowed, key
        self.value = None if value is _UNSET else value
        self.structured = message is None
        if message is None:
            if field is None and key is None or value is _UNSET or allowed is None:
                raise TypeError("ConfigError needs a message, or field (or key), value and allowed")
            where = key if key is not None else f"{owner}: {field}" if owner else field
            message = f"{where}={self.value!r} is invalid; allowed: {allowed}"
        super().__init__(message)

    def at(self, key: str) -> ConfigError:
        """The same error named by its config key ``key`` (``plant.x_max``)."""
        return ConfigError(owner=self.owner, field=self.field, value=self.value, allowed=self.allowed, key=key)


def require(ok: bool, owner: str, field: str, value: Any, allowed: str) -> None:
    """Raise :class:`ConfigError` (``owner``, ``field``, ``value``, ``allowed``) unless ``ok``."""
    if not ok:
        raise ConfigError(owner=owner, field=field, value=value, allowed=allowed)
