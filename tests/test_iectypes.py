import math

import numpy as np
import pytest

from plc_runtime.image.iectypes import (
    IecType,
    ValueError_,
    check_value,
    format_time,
    parse_time_literal,
)


@pytest.mark.parametrize(
    ("text", "ms"),
    [("T#250ms", 250), ("T#1s", 1000), ("T#1m30s", 90_000), ("T#1h2m3s4ms", 3_723_004),
     ("TIME#2d", 172_800_000), ("T#-5s", -5000), ("t#1.5s", 1500), ("T#1m_30s", 90_000)],
)
def test_time_literals(text: str, ms: int) -> None:
    assert parse_time_literal(text) == ms


@pytest.mark.parametrize("bad", ["5s", "T#", "T#5x", "T#s", "1000"])
def test_bad_time_literals(bad: str) -> None:
    with pytest.raises(ValueError, match="IEC TIME literal"):
        parse_time_literal(bad)


def test_format_time_round_trip() -> None:
    for ms in (0, 1, 999, 1000, 61_001, 3_723_004, -90_000):
        assert parse_time_literal(format_time(ms)) == ms
    assert format_time(90_000) == "T#1m30s"


@pytest.mark.parametrize(
    ("typ", "lo", "hi"),
    [(IecType.INT, -32768, 32767), (IecType.DINT, -(2**31), 2**31 - 1), (IecType.UINT, 0, 65535),
     (IecType.UDINT, 0, 2**32 - 1), (IecType.WORD, 0, 65535), (IecType.DWORD, 0, 2**32 - 1)],
)
def test_integer_limits(typ: IecType, lo: int, hi: int) -> None:
    assert check_value(typ, lo) == lo
    assert check_value(typ, hi) == hi
    for out in (lo - 1, hi + 1):
        with pytest.raises(ValueError_) as exc:
            check_value(typ, out)
        assert exc.value.reason == "range"
    # the storage dtype holds exactly the natural limits
    info = typ.info
    assert np.iinfo(info.dtype).min == lo and np.iinfo(info.dtype).max == hi


def test_type_checks() -> None:
    assert check_value(IecType.BOOL, True) is True
    assert check_value(IecType.BOOL, 0) is False
    with pytest.raises(ValueError_, match="BOOL takes true/false") as e:
        check_value(IecType.BOOL, 2)
    assert e.value.reason == "type"
    with pytest.raises(ValueError_, match="takes an integer"):
        check_value(IecType.INT, 1.5)
    with pytest.raises(ValueError_, match="boolean"):
        check_value(IecType.INT, True)
    assert check_value(IecType.INT, 3.0) == 3
    with pytest.raises(ValueError_, match="takes a number"):
        check_value(IecType.REAL, "1.0")
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError_) as e:
            check_value(IecType.REAL, bad)
        assert e.value.reason == "nan"
    with pytest.raises(ValueError_, match="does not fit in a REAL"):
        check_value(IecType.REAL, 1e39)
    assert check_value(IecType.LREAL, 1e39) == 1e39
    assert check_value(IecType.TIME, "T#2s") == 2000


def test_declared_range() -> None:
    assert check_value(IecType.REAL, 5, 0, 10) == 5.0
    with pytest.raises(ValueError_, match=r"10.5 is outside the range \[0, 10\]"):
        check_value(IecType.REAL, 10.5, 0, 10)
    with pytest.raises(ValueError_, match=r"outside the range \[1000, 5000\]"):
        check_value(IecType.TIME, "T#500ms", 1000, 5000)
