"""Property tests (Hypothesis): any gait or config document is either accepted
and round-trips through the project's writer, or refused with the project's
own error; no other exception, ever."""

import dataclasses
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zmpgait.evolution.config import EvolveConfig, config_from_dict
from zmpgait.gait.io import dump_gait, gait_from_dict
from zmpgait.gait.params import _GROUP_TYPES, _TOP_KEYS, ParameterError

SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

_scalars = st.one_of(st.booleans(), st.integers(-10**6, 10**6),
                     st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
_values = st.one_of(_scalars, st.lists(_scalars, max_size=6))


def _document(tables: dict[str, list[str]], top: list[str]) -> st.SearchStrategy:
    """Documents with known and unknown tables and keys, values of any kind."""
    def table(keys: list[str]) -> st.SearchStrategy:
        return st.dictionaries(st.one_of(st.sampled_from(keys), st.text(max_size=6)),
                               _values, max_size=4)
    known = st.fixed_dictionaries({}, optional={name: table(keys)
                                                for name, keys in tables.items()})
    extra = st.dictionaries(st.one_of(st.sampled_from(top or ["x"]), st.text(max_size=6)),
                            _values, max_size=2)
    return st.builds(lambda a, b: {**b, **a}, known, extra)


_GAIT_TABLES = {name: [f.name for f in dataclasses.fields(cls)]
                for name, cls in _GROUP_TYPES.items()}


@SETTINGS
@given(_document(_GAIT_TABLES, list(_TOP_KEYS)))
def test_any_gait_document_is_accepted_and_round_trips_or_refused(doc):
    import tomllib

    try:
        gait = gait_from_dict(doc)
    except ParameterError:
        return
    again = gait_from_dict(tomllib.loads(dump_gait(gait)))
    assert _same(again, gait)


def _same(a, b) -> bool:
    """Equal, NaN-aware (a NaN that a field accepts must read back as NaN)."""
    da, db = dataclasses.asdict(a), dataclasses.asdict(b)

    def eq(x, y):
        if isinstance(x, float) and isinstance(y, float):
            return x == y or (math.isnan(x) and math.isnan(y))
        if isinstance(x, dict):
            return x.keys() == y.keys() and all(eq(x[k], y[k]) for k in x)
        if isinstance(x, list | tuple):
            return len(x) == len(y) and all(eq(p, q) for p, q in zip(x, y, strict=True))
        return x == y

    return eq(da, db)


_CONFIG_TABLES = {name: [f.name for f in dataclasses.fields(type(part))
                         if f.name != "weights"]
                  for name, part in (("run", EvolveConfig().run), ("ga", EvolveConfig().ga),
                                     ("trial", EvolveConfig().trial),
                                     ("metrics", EvolveConfig().metrics),
                                     ("weights", EvolveConfig().metrics.weights),
                                     ("objective", EvolveConfig().objective))}


@SETTINGS
@given(_document(_CONFIG_TABLES, []))
def test_any_config_document_is_accepted_and_round_trips_or_refused(doc):
    import tomllib

    try:
        cfg = config_from_dict(doc)
    except ParameterError:
        return
    again = config_from_dict(tomllib.loads(cfg.to_toml()))
    assert _same(again, cfg)
    assert again.to_toml() == cfg.to_toml()  # the writer is a fixed point
