"""The PIG-Nav network: ViT building blocks (`vit`), output heads (`heads`), the model (`pignav`)."""

from .pignav import PigNavModel

__all__ = ["PigNavModel"]
