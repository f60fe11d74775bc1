"""The task prompt as conversational messages for TRL, in the two wordings the paper's work used.

- ``appendix`` (default): the paper's appendix "Prompts Template", word for word.
- ``released``: the wording of the released FlightGPT / SA-GCS training data (FlightGPT's
  ``LLaMA-Factory/data/process_data.py``: "equipped for", bracketed section titles, "Street-related landmark
  regions", "always positioned near"), which the published models were trained and evaluated with. Its
  markdown line breaks (two trailing spaces) are kept.

The image is not a content block here: TRL puts the map image before the first user text from the
dataset's ``image`` column, so the stored prompt stays plain text messages.
"""

from __future__ import annotations

SYSTEM_MESSAGE = "You are an intelligent autonomous aerial vehicle (UAV) capable of real-world navigation and visual target localization."

USER_TEMPLATE = """Mission Objective:
Your mission is to locate a specific target described in natural language instructions.

Details of the Target:
{description}

Environmental Perception:
- The UAV's current position is indicated by the starting point of an arrow in the image, with its heading angle represented by the arrow's direction.
- The yellow box outlines the UAV's current camera field of view on the map, centered at pixel coordinates: cur_pose = {cur_pose}.
- Landmark regions are highlighted with red masks.

Operational Guidance:
- The target is usually located near a red-masked landmark.
- Use both the target description and the visual input to identify the most relevant red-masked landmark region.
- Infer the relative position of the target with respect to that landmark.

Output Format Specification:
- Present your reasoning process within <think> and </think> tags.
- Provide your final answer within <answer> and </answer> tags in the following format: {{"target_location": [x, y]}}
Your reasoning may include:
    - A semantic interpretation of the target description.
    - Identification of the correct landmark region.
    - The bounding box of that region in the following format: {{"landmark_bbox": [x1, y1, x2, y2]}}"""


RELEASED_SYSTEM_MESSAGE = "You are an intelligent autonomous aerial vehicle (UAV) equipped for real-world navigation and visual target localization."

RELEASED_USER_TEMPLATE = "\n".join(
    [
        "[Mission Objective]  ",
        "Your mission is to locate a specific target described via natural language instructions.",
        "",
        "[Details of the Target]  ",
        "{description}",
        "",
        "[Environmental Perception]  ",
        "- The UAV's current position is indicated by the starting point of an arrow in the image, with its orientation represented by the arrow's direction.  ",
        "- The yellow box outlines the UAV's current field of view, centered at pixel coordinates: cur_pose = {cur_pose}.  ",
        "- Street-related landmark regions are visually marked using red masks.",
        "",
        "[Operational Guidance]  ",
        "- The target is always positioned near a red-masked street landmark.  ",
        "- Use both the instruction and the visual scene to identify the most relevant red-masked landmark region.  ",
        "- Reason about the likely relative position of the target with respect to that landmark.",
        "",
        "[Output Format Specification]  ",
        "- Present your reasoning within `<think>` and `</think>` tags.  ",
        "  For example, your reasoning may include the following elements:  ",
        "  - A semantic interpretation of the instruction.  ",
        "  - Identification of the correct landmark region.  ",
        "  - The bounding box of that region in the format:  ",
        '    `{{"landmark_bbox": [x1, y1, x2, y2]}}`  ',
        "",
        "- Then provide your final answer within `<answer>` and `</answer>` tags as:  ",
        '  `{{"target_location": [x, y]}}`',
        "    ",
        "    ",
    ]
)

PROMPTS = {"appendix": (SYSTEM_MESSAGE, USER_TEMPLATE), "released": (RELEASED_SYSTEM_MESSAGE, RELEASED_USER_TEMPLATE)}


def _check_style(style: str) -> None:
    if style not in PROMPTS:
        raise ValueError(f"Unknown prompt {style!r}; expected one of {sorted(PROMPTS)}.")


def user_prompt(description: str, cur_pose_px: tuple[float, float], style: str = "appendix") -> str:
    """The user turn: the target description and the UAV's pixel position ``[col, row]`` on the map image."""
    _check_style(style)
    col, row = cur_pose_px
    return PROMPTS[style][1].format(description=description, cur_pose=f"[{int(round(col))}, {int(round(row))}]")


def navigation_prompt(description: str, cur_pose_px: tuple[float, float], style: str = "appendix") -> list[dict]:
    """``[system, user]`` messages in the ``style`` wording; pair them with the rendered map as the row's ``image``."""
    _check_style(style)
    return [
        {"role": "system", "content": PROMPTS[style][0]},
        {"role": "user", "content": user_prompt(description, cur_pose_px, style)},
    ]


def tokenizer_corpus() -> list[str]:
    """Text a tokenizer for this task should know: the prompt, the answer format and CityNav's vocabulary."""
    from .synth import CAR_COLOURS, COMPASS, PARK_NAMES, PLACE_NAMES, ROAD_NAMES, ROOF_COLOURS

    words = list(CAR_COLOURS) + list(ROOF_COLOURS) + COMPASS + PLACE_NAMES + ROAD_NAMES + PARK_NAMES
    answer = '<think>The target is the white car. {"landmark_bbox": [12, 34, 56, 78]}</think>\n<answer>{"target_location": [90, 12]}</answer>'
    return [
        SYSTEM_MESSAGE,
        USER_TEMPLATE,
        answer,
        " ".join(words),
        "0123456789 [], : car building parked near along",
    ] * 4
