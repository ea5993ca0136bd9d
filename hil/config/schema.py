"""The typed-configuration mechanism, as hil imports it: :mod:`drivers.schema` (it lives in
``drivers`` so that each backend can declare its options with it without importing ``hil``)."""

from drivers.schema import (
    build,
    check,
    describe,
    dump,
    fields_of,
    first_line,
    nonfinite_key,
    reference,
    type_of,
)

__all__ = ["build", "check", "describe", "dump", "fields_of", "first_line", "nonfinite_key",
           "reference", "type_of"]
