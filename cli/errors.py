"""User-caused errors: one clear line and a non-zero exit, never a traceback."""

from __future__ import annotations

from collections.abc import Iterable


class UserError(ValueError):
    """Bad input a user can fix (unknown name, bad number, unusable path)."""


def choice(value: str, valid: Iterable[str], what: str) -> str:
    valid = list(valid)
    if value not in valid:
        raise UserError(f"unknown {what} {value!r}; valid choices: {', '.join(valid)}")
    return value


def positive(value: int | float, what: str) -> int | float:
    if value is None or value <= 0:
        raise UserError(f"{what} must be a positive number, got {value}")
    return value


def non_negative(value: int | float, what: str) -> int | float:
    if value is None or value < 0:
        raise UserError(f"{what} must be zero or positive, got {value}")
    return value


def int_list(text: str, what: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{what} must be a comma-separated list of integers, got {text!r}") \
            from None
    if not values:
        raise UserError(f"{what} is empty")
    for v in values:
        positive(v, what)
    return values
