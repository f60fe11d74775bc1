"""CityNav UAV vision-language navigation: data, synthetic city, map rendering, prompts, datasets, rewards,
closed-loop evaluation. May import ``trl_curriculum``; ``trl_curriculum`` never imports this package."""
