"""The text of a TRL completion or prompt, plain (a string) or conversational (a list of messages).

Shared by every reward and parser that reads model output, here and in domain packages; never raises.
"""

from __future__ import annotations


def _contents(messages, roles: tuple[str, ...] | None) -> str:
    """The text of ``messages`` whose role is in ``roles`` (all when None; a message without one counts as the
    assistant's): string contents and text blocks, joined by newlines; anything else is skipped."""
    parts = []
    for message in messages:
        if not isinstance(message, dict) or (roles is not None and message.get("role", "assistant") not in roles):
            continue
        content = message.get("content")
        if isinstance(content, str):
            parts.append(content)
        elif isinstance(content, list):
            parts.extend(str(block.get("text", "")) for block in content if isinstance(block, dict))
    return "\n".join(parts)


def completion_text(completion) -> str:
    """Text of a plain completion, or of a conversational one (the assistant messages' contents, joined)."""
    if isinstance(completion, str):
        return completion
    if isinstance(completion, dict):
        completion = [completion]
    if isinstance(completion, (list, tuple)):
        return _contents(completion, roles=("assistant",))
    return "" if completion is None else str(completion)


def prompt_text(prompt) -> str:
    """Text of a plain prompt, or of a conversational one (every message's contents, joined); '' for anything
    else."""
    if isinstance(prompt, str):
        return prompt
    return _contents(prompt, roles=None) if isinstance(prompt, (list, tuple)) else ""
