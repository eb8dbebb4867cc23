"""Checkpoints bundled with pignav-sdk, installed as ``pignav_sdk.bundled``.

Each subfolder is one checkpoint (``config.json`` + ``model.safetensors`` + ``MODEL_CARD.md``) and is
addressable by its folder name: ``Policy.from_pretrained("<name>")``.
"""
