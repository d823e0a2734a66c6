"""The MCAP reader's one-pass JSON decoding gives what per-message json.loads gives."""

from __future__ import annotations

import json

import pytest

from mavpost.formats.mcap import _json_messages

CASES = [
    [b'{"t_gps_s":1398778440.01,"lat_rad":0.91,"x":null}', b'{"rows":[{"sat":"G05"}]}'],
    [b'{"a":1}', b' {"b":2}'],  # whitespace around a value: the plain way
    [b'{"a":1} ', b"{}"],
    [b'{"a":"\xc3\xa9"}', b"{}"],  # not ASCII
    [b"1", b"2", b"[]"],
    [],
]
BAD = [[b"[1", b"2]"], [b"1,2", b"3"], [b'{"a":"}', b'{"}'], [b"{}", b""], [b"{} {}"]]


@pytest.mark.parametrize("data", CASES)
def test_same_values_as_json_loads(data: list[bytes]) -> None:
    assert _json_messages(data) == [json.loads(d) for d in data]


@pytest.mark.parametrize("data", BAD)
def test_a_message_that_is_not_one_json_value_is_an_error(data: list[bytes]) -> None:
    with pytest.raises(ValueError):
        _json_messages(data)
