"""A config section's refusal, compared word for word: pydantic's message of the one error raised, exactly."""

from __future__ import annotations

from typing import Any

import pytest
from pydantic import ValidationError


def refusal(model: Any, given: Any) -> str:
    """The message (without pydantic's "Value error, " prefix) of the one error ``model.model_validate(given)``
    raises; fails when it validates or raises more than one error. Compare it with ``==``: a substring test lets a
    message with text added around it pass."""
    with pytest.raises(ValidationError) as err:
        model.model_validate(given)
    messages = [e["msg"] for e in err.value.errors()]
    assert len(messages) == 1, messages
    return messages[0].removeprefix("Value error, ")
