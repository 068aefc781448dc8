"""Release authoring: from sources, ground truth and challenge labels (or a JSON recipe)
to a validated release; the recipe of the embedded ``mini`` release.
"""


from orbit_builder.authoring.author import author_release, derive_release
from orbit_builder.authoring.mini import mini_recipe
from orbit_builder.authoring.recipe import Recipe, load_recipe

__all__ = [
    "Recipe", "author_release", "derive_release", "load_recipe", "mini_recipe"
]
