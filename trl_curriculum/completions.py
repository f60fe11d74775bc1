"""The text of a TRL completion, plain (a string) or conversational (a list of messages).

Shared by every reward and parser that reads model output, here and in domain packages; never raises.
"""

from __future__ import annotations


def completion_text(completion) -> str:
    """Text of a plain completion, or of a conversational one (the assistant messages' contents, joined)."""
    if isinstance(completion, str):
        return completion
    if isinstance(completion, dict):
        completion = [completion]
    if isinstance(completion, (list, tuple)):
        parts = []
        for message in completion:
            if not isinstance(message, dict) or message.get("role", "assistant") != "assistant":
                continue
            content = message.get("content")
            if isinstance(content, str):
                parts.append(content)
            elif isinstance(content, list):
                parts.extend(str(block.get("text", "")) for block in content if isinstance(block, dict))
        return "\n".join(parts)
    return "" if completion is None else str(completion)
