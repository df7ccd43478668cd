"""Error topics (core.errors.Topic): one definition, a CLI hint for each, no topic outside it."""
import pytest

from rrrt_runtime import RRRTError
from rrrt_runtime.cli import HINTS
from rrrt_runtime.core.errors import Topic


def test_every_topic_has_a_hint_and_every_hint_a_topic():
    assert set(HINTS) == set(Topic)


def test_a_topic_given_by_its_value_is_the_member_and_an_unknown_one_is_refused():
    assert RRRTError("no drive", topic="no-drive").topic is Topic.NO_DRIVE
    assert RRRTError("plain").topic is None
    with pytest.raises(ValueError, match="'no-such-topic' is not a valid Topic"):
        RRRTError("x", topic="no-such-topic")
