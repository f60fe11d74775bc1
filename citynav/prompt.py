"""The paper's prompt (appendix "Prompts Template"), as conversational messages for TRL.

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


def user_prompt(description: str, cur_pose_px: tuple[float, float]) -> str:
    """The user turn: the target description and the UAV's pixel position ``[col, row]`` on the map image."""
    col, row = cur_pose_px
    return USER_TEMPLATE.format(description=description, cur_pose=f"[{int(round(col))}, {int(round(row))}]")


def navigation_prompt(description: str, cur_pose_px: tuple[float, float]) -> list[dict]:
    """``[system, user]`` messages; pair them with the rendered map as the row's ``image``."""
    return [
        {"role": "system", "content": SYSTEM_MESSAGE},
        {"role": "user", "content": user_prompt(description, cur_pose_px)},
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
